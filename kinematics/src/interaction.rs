//! Interaction matrices L (feature velocity = L · camera twist (v, ω) in
//! the camera frame).
//!
//! Convention everywhere: ṡ = L v_c, with v_c = (v, ω) the twist of the
//! camera expressed in the current camera frame c, the target being static
//! (Chaumette & Hutchinson 2006, eq. 1–2). The tests check each matrix
//! against finite differences of the feature under `twist::exp_map`.

use crate::twist::{half_cot_coefficient, skew, thetau};
use nalgebra::{Isometry3, Matrix3, SMatrix, Vector3};

/// Interaction matrix of a normalized image point (x, y) at depth Z
/// (Chaumette & Hutchinson 2006, eq. 11):
/// [-1/Z 0 x/Z xy -(1+x²) y; 0 -1/Z y/Z 1+y² -xy -x].
pub fn point_xy(x: f64, y: f64, z: f64) -> SMatrix<f64, 2, 6> {
    let inv_z = 1.0 / z;
    SMatrix::<f64, 2, 6>::new(
        -inv_z,
        0.0,
        x * inv_z,
        x * y,
        -(1.0 + x * x),
        y,
        0.0,
        -inv_z,
        y * inv_z,
        1.0 + y * y,
        -x * y,
        -x,
    )
}

/// Interaction matrix of the pixel coordinates (u, v): diag(px, py) · point_xy.
pub fn point_uv(px: f64, py: f64, x: f64, y: f64, z: f64) -> SMatrix<f64, 2, 6> {
    let mut l = point_xy(x, y, z);
    l.row_mut(0).scale_mut(px);
    l.row_mut(1).scale_mut(py);
    l
}

/// The PBVS feature s = (c*t_c, θu) of the current camera c relative to the
/// desired camera c*, computed from the target pose in the current camera
/// (cMo) and in the desired one (c*Mo). Returns (t, θu): the translation and
/// the θu of c*Mc = c*Mo · (cMo)⁻¹. s* = 0 at the goal.
pub fn pbvs_feature(
    c_m_o: &Isometry3<f64>,
    cd_m_o: &Isometry3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let cd_m_c = cd_m_o * c_m_o.inverse();
    (
        cd_m_c.translation.vector,
        thetau(&cd_m_c.rotation.to_rotation_matrix()),
    )
}

/// Interaction matrix of s = (c*t_c, θu), θu that of c*Rc (Chaumette &
/// Hutchinson 2006, eq. 23): [c*Rc 0; 0 L_θu] with
/// L_θu = I + θ/2 [u]× + (1 − sinc θ / sinc²(θ/2)) [u]×².
///
/// Sign of the [u]× term: with ω expressed in c, d(c*Rc)/dt = c*Rc [ω]×, and
/// the θu of c*Rc then moves with +θ/2 [u]× (ViSP's vpFeatureThetaU, type
/// cdRc). The tutorial prints −θ/2, the form for θu of cRc* / ω in c*; the
/// finite-difference test in this module pins the sign used here.
/// Computed as I + ½ [θu]× + k(θ) [θu]×² so it stays exact as θ → 0.
pub fn pbvs(cd_r_c: &Matrix3<f64>, thetau: &Vector3<f64>) -> SMatrix<f64, 6, 6> {
    let tu_x = skew(thetau);
    let l_thetau =
        Matrix3::identity() + tu_x * 0.5 + tu_x * tu_x * half_cot_coefficient(thetau.norm());
    let mut l = SMatrix::<f64, 6, 6>::zeros();
    l.fixed_view_mut::<3, 3>(0, 0).copy_from(cd_r_c);
    l.fixed_view_mut::<3, 3>(3, 3).copy_from(&l_thetau);
    l
}
