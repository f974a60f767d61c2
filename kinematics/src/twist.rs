//! Twist transforms and rotation helpers.

use nalgebra::{Isometry3, Matrix3, Matrix6, Rotation3, Vector3};

/// Velocity twist transform aVb of pose aMb (ViSP's vpVelocityTwistMatrix):
/// [aRb  [a_t_b]× aRb; 0  aRb], so that v_a = aVb v_b for twists (v, ω).
pub fn velocity_twist(a_m_b: &Isometry3<f64>) -> Matrix6<f64> {
    todo!()
}

/// Skew-symmetric matrix [v]× such that [v]× w = v × w.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    todo!()
}

/// Rotation from ViSP's Rxyz angles (rad): R = Rx(φ) Ry(θ) Rz(ψ).
pub fn rxyz(phi: f64, theta: f64, psi: f64) -> Rotation3<f64> {
    todo!()
}

/// θu vector of a rotation (angle × unit axis), robust near 0 and π.
pub fn thetau(r: &Rotation3<f64>) -> Vector3<f64> {
    todo!()
}

/// Rotation of a θu vector.
pub fn from_thetau(tu: &Vector3<f64>) -> Rotation3<f64> {
    todo!()
}

/// Pose from translation (m) and θu (rad).
pub fn pose(t: [f64; 3], tu: [f64; 3]) -> Isometry3<f64> {
    todo!()
}
