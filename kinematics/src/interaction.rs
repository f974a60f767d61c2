//! Interaction matrices L (feature velocity = L · camera twist (v, ω) in
//! the camera frame).

use nalgebra::{Isometry3, Matrix3, SMatrix, Vector3};

/// Interaction matrix of a normalized image point (x, y) at depth Z
/// (Chaumette & Hutchinson 2006, eq. 11):
/// [-1/Z 0 x/Z xy -(1+x²) y; 0 -1/Z y/Z 1+y² -xy -x].
pub fn point_xy(x: f64, y: f64, z: f64) -> SMatrix<f64, 2, 6> {
    todo!()
}

/// Interaction matrix of the pixel coordinates (u, v): diag(px, py) · point_xy.
pub fn point_uv(px: f64, py: f64, x: f64, y: f64, z: f64) -> SMatrix<f64, 2, 6> {
    todo!()
}

/// The PBVS feature s = (c*t_c, θu) of the current camera c relative to the
/// desired camera c*, computed from the target pose in the current camera
/// (cMo) and in the desired one (c*Mo). Returns (t, θu).
pub fn pbvs_feature(c_m_o: &Isometry3<f64>, cd_m_o: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    todo!()
}

/// Interaction matrix of s = (c*t_c, θu) (Chaumette & Hutchinson 2006, eq. 23):
/// [c*Rc 0; 0 L_θu], L_θu = I − θ/2 [u]× + (1 − sinc θ / sinc²(θ/2)) [u]×².
pub fn pbvs(cd_r_c: &Matrix3<f64>, thetau: &Vector3<f64>) -> SMatrix<f64, 6, 6> {
    todo!()
}
