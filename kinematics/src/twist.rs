//! Twist transforms and rotation helpers.
//!
//! Conventions (ViSP's): a twist is (v, ω), linear velocity first, both
//! expressed in the frame the twist is named after. `aMb` (`a_m_b`) is the
//! pose of frame b in frame a, so `a_p = aMb · b_p`.
//!
//! - `velocity_twist`: aVb of vpVelocityTwistMatrix.
//! - `skew`, `rxyz`, `rxyz_angles`: [v]× and ViSP's vpRxyzVector.
//! - `thetau`, `from_thetau`, `pose`: θu ↔ R and pose construction.
//! - `exp_map`, `log_map`: ViSP's vpExponentialMap (constant twist during dt
//!   ↔ displacement).

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};

/// Below this angle (rad) the θ-dependent coefficients use their Taylor
/// series to θ⁴ (truncation < 1e-16; the closed forms lose digits to
/// cancellation there).
const SMALL_ANGLE: f64 = 1e-2;

/// Velocity twist transform aVb of pose aMb (ViSP's vpVelocityTwistMatrix):
/// [aRb  [a_t_b]× aRb; 0  aRb], so that v_a = aVb v_b for twists (v, ω).
///
/// v_b is the twist of a body expressed in frame b; v_a is the twist of the
/// same rigid motion expressed in frame a (velocity of the point at a's
/// origin, angular velocity in a's axes). The inverse of aVb is bVa, the
/// transform of aMb⁻¹.
pub fn velocity_twist(a_m_b: &Isometry3<f64>) -> Matrix6<f64> {
    let a_r_b = a_m_b.rotation.to_rotation_matrix().into_inner();
    let t_x_r = skew(&a_m_b.translation.vector) * a_r_b;
    let mut a_v_b = Matrix6::zeros();
    a_v_b.fixed_view_mut::<3, 3>(0, 0).copy_from(&a_r_b);
    a_v_b.fixed_view_mut::<3, 3>(0, 3).copy_from(&t_x_r);
    a_v_b.fixed_view_mut::<3, 3>(3, 3).copy_from(&a_r_b);
    a_v_b
}

/// Skew-symmetric matrix [v]× such that [v]× w = v × w.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation from ViSP's Rxyz angles (rad): R = Rx(φ) Ry(θ) Rz(ψ).
pub fn rxyz(phi: f64, theta: f64, psi: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), phi)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), theta)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), psi)
}

/// ViSP's Rxyz angles [φ, θ, ψ] (rad) of a rotation, the inverse of `rxyz`:
/// φ, ψ ∈ (−π, π], θ ∈ [−π/2, π/2]. At θ = ±π/2 (gimbal lock) only φ ± ψ is
/// defined; some valid pair is returned.
pub fn rxyz_angles(r: &Rotation3<f64>) -> [f64; 3] {
    let m = r.matrix();
    // R = Rx Ry Rz: R02 = sθ, R12 = −sφ cθ, R22 = cφ cθ, R00 = cθ cψ, R01 = −cθ sψ.
    let phi = (-m[(1, 2)]).atan2(m[(2, 2)]);
    let (s_phi, c_phi) = phi.sin_cos();
    let theta = m[(0, 2)].atan2(c_phi * m[(2, 2)] - s_phi * m[(1, 2)]);
    // Row 1 of Rx(φ)ᵀ R = Ry(θ) Rz(ψ) is (sψ, cψ, 0), valid at any θ.
    let psi = (c_phi * m[(1, 0)] + s_phi * m[(2, 0)]).atan2(c_phi * m[(1, 1)] + s_phi * m[(2, 1)]);
    [phi, theta, psi]
}

/// θu vector of a rotation (angle × unit axis), robust near 0 and π.
///
/// θ ∈ [0, π]. Goes through the unit quaternion (Shepperd's method in
/// nalgebra), which stays accurate at θ → π where the trace-based formula
/// loses the axis. At θ = π exactly, u and −u give the same rotation; either
/// may be returned.
pub fn thetau(r: &Rotation3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(r);
    let (mut w, mut v) = (q.w, q.imag());
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let n = v.norm();
    if n < 1e-8 {
        // 2 atan2(n, w) / n = (2 / w)(1 − n²/(3w²) + …), w ≈ 1 here.
        v * (2.0 / w)
    } else {
        v * (2.0 * n.atan2(w) / n)
    }
}

/// Rotation of a θu vector.
pub fn from_thetau(tu: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*tu)
}

/// Pose from translation (m) and θu (rad).
pub fn pose(t: [f64; 3], tu: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(tu[0], tu[1], tu[2])),
    )
}

/// Displacement of a frame moving with the constant twist `v` = (v, ω),
/// expressed in that (moving) frame, during `dt` seconds (ViSP's
/// vpExponentialMap::direct): returns aMa' where a is the frame at the start
/// and a' at the end. So a camera at fMc with twist v_c ends at fMc · exp_map(v_c, dt).
///
/// R = exp([ω dt]×), t = (I + (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×²) v dt, φ = ω dt.
pub fn exp_map(v: &Vector6<f64>, dt: f64) -> Isometry3<f64> {
    let rho = Vector3::new(v[0], v[1], v[2]) * dt;
    let phi = Vector3::new(v[3], v[4], v[5]) * dt;
    let theta2 = phi.norm_squared();
    let theta = theta2.sqrt();
    let (a, b) = if theta < SMALL_ANGLE {
        let theta4 = theta2 * theta2;
        (
            0.5 - theta2 / 24.0 + theta4 / 720.0,
            1.0 / 6.0 - theta2 / 120.0 + theta4 / 5040.0,
        )
    } else {
        let (s, c) = theta.sin_cos();
        ((1.0 - c) / theta2, (theta - s) / (theta2 * theta))
    };
    let phi_x = skew(&phi);
    let v_left = Matrix3::identity() + phi_x * a + phi_x * phi_x * b;
    Isometry3::from_parts(
        Translation3::from(v_left * rho),
        UnitQuaternion::from_scaled_axis(phi),
    )
}

/// Inverse of `exp_map` with dt = 1 (ViSP's vpExponentialMap::inverse with
/// dt = 1): the twist (v, ω) that moves a frame by `a_m_b` in one second.
/// ω = θu of aRb, v = V⁻¹ a_t_b with
/// V⁻¹ = I − ½ [φ]× + (1 − (θ/2) cot(θ/2))/θ² [φ]×² (valid for θ < π).
pub fn log_map(a_m_b: &Isometry3<f64>) -> Vector6<f64> {
    let phi = thetau(&a_m_b.rotation.to_rotation_matrix());
    let phi_x = skew(&phi);
    let v_inv =
        Matrix3::identity() - phi_x * 0.5 + phi_x * phi_x * half_cot_coefficient(phi.norm());
    let v = v_inv * a_m_b.translation.vector;
    Vector6::new(v.x, v.y, v.z, phi.x, phi.y, phi.z)
}

/// (1 − (θ/2) cot(θ/2)) / θ², the [φ]×² coefficient shared by V⁻¹ of the
/// exponential map and by L_θu (1 − sinc θ / sinc²(θ/2) = 1 − (θ/2) cot(θ/2)).
/// Finite on [0, 2π); 1/12 at θ = 0, 1/π² at θ = π.
pub(crate) fn half_cot_coefficient(theta: f64) -> f64 {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        let half = 0.5 * theta;
        (1.0 - half * half.cos() / half.sin()) / (theta * theta)
    }
}

#[cfg(test)]
mod tests {
    use super::half_cot_coefficient;
    use std::f64::consts::PI;

    #[test]
    fn half_cot_coefficient_is_continuous_across_the_series_threshold() {
        let below = half_cot_coefficient(super::SMALL_ANGLE * (1.0 - 1e-9));
        let above = half_cot_coefficient(super::SMALL_ANGLE * (1.0 + 1e-9));
        assert!(
            (below - above).abs() < 1e-9,
            "series {below} and closed form {above} must agree at the threshold"
        );
    }

    #[test]
    fn half_cot_coefficient_takes_its_limit_values() {
        assert!(
            (half_cot_coefficient(0.0) - 1.0 / 12.0).abs() < 1e-15,
            "1/12 at θ = 0"
        );
        assert!(
            (half_cot_coefficient(PI) - 1.0 / (PI * PI)).abs() < 1e-15,
            "1/π² at θ = π"
        );
        // θ = 1: (1 − 0.5 cot 0.5) / 1.
        let expected = 1.0 - 0.5 / 0.5_f64.tan();
        assert!(
            (half_cot_coefficient(1.0) - expected).abs() < 1e-15,
            "closed form at θ = 1"
        );
    }
}
