//! The 6-DOF Cartesian (gantry) robot simulated by Marchand et al. 1996 and
//! Kermorgant & Chaumette 2011: three prismatic joints (x, y, z) then three
//! revolute joints. Limits from Marchand 1996, Tables 1–2.
//!
//! The robot of those papers is IRISA's Afma6; the model follows ViSP's
//! vpAfma6 with its 5–6 coupling and 5–6 offset set to zero, so the
//! end-effector frame e sits at the wrist centre:
//!
//! fMe = Trans(q1, q2, q3) · Rz(q4) · Rx(q5) · R0 · Rz(q6),
//! R0 = [0 1 0; 0 0 1; 1 0 0] (columns: e's x, y, z in the base at q4..6 = 0).
//!
//! q1, q2, q3 translate along the base x, y, z; q4 turns about the base z,
//! q5 about the turned x, q6 about the tool axis z_e = (−s4 c5, c4 c5, s5).
//! At q5 = ±90° z_e is aligned with the q4 axis: the wrist is singular there
//! (Marchand 1996, Fig. 7d: "singularity is for q5 = 90°"). At q = 0 the tool
//! axis z_e points along the base y.
//!
//! Default limits (Tables 1–2): q1 ∈ [−740, 750] mm, q2 ∈ [−750, 640] mm,
//! q3 ∈ [−496, 500] mm, q4 ∈ [−171°, 162°], q5 ∈ [−5°, 141°], q6 ∈ [−90°, 90°].
//! Default speeds: ViSP's vpRobot defaults, 0.2 m/s and 0.7 rad/s.

use crate::robot::{e_j_e_from_f_j_e, Jacobian, JointKind, Robot, MAX_DOF};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// fRe at q4 = q5 = q6 = 0 (vpAfma6's fMe at zero).
const R0: Matrix3<f64> = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0);

fn f_r_e(q: &[f64; MAX_DOF]) -> Matrix3<f64> {
    let rz4 = Rotation3::from_axis_angle(&Vector3::z_axis(), q[3]);
    let rx5 = Rotation3::from_axis_angle(&Vector3::x_axis(), q[4]);
    let rz6 = Rotation3::from_axis_angle(&Vector3::z_axis(), q[5]);
    (rz4 * rx5).into_inner() * R0 * rz6.into_inner()
}

/// The 6-DOF gantry with configurable joint limits and maximum speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Gantry6 {
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
}

impl Default for Gantry6 {
    /// Marchand 1996, Tables 1–2, in m and rad; 0.2 m/s, 0.7 rad/s.
    fn default() -> Self {
        let deg = PI / 180.0;
        Self {
            q_min: [
                -0.740,
                -0.750,
                -0.496,
                -171.0 * deg,
                -5.0 * deg,
                -90.0 * deg,
                0.0,
            ],
            q_max: [
                0.750,
                0.640,
                0.500,
                162.0 * deg,
                141.0 * deg,
                90.0 * deg,
                0.0,
            ],
            dq_max: [0.2, 0.2, 0.2, 0.7, 0.7, 0.7, 0.0],
        }
    }
}

impl Gantry6 {
    /// End-effector → camera eMc: the identity (camera at the wrist centre,
    /// optical axis along the q6 axis), as ViSP's generic Afma6 camera.
    pub fn e_m_c_default() -> Isometry3<f64> {
        Isometry3::identity()
    }
}

impl Robot for Gantry6 {
    fn name(&self) -> &'static str {
        "gantry6"
    }
    fn dof(&self) -> usize {
        6
    }
    fn joint_kind(&self, i: usize) -> JointKind {
        if i < 3 {
            JointKind::Prismatic
        } else {
            JointKind::Revolute
        }
    }
    crate::limits_from_fields!();
    fn f_m_e(&self, q: &[f64; MAX_DOF]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(q[0], q[1], q[2]),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(f_r_e(q))),
        )
    }
    /// [I 0; 0 [e_z  Rz(q4) e_x  z_e]]: the wrist does not move the origin.
    fn f_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        let (s4, c4) = q[3].sin_cos();
        let (s5, c5) = q[4].sin_cos();
        let mut f_j_e = Jacobian::zeros();
        f_j_e[(0, 0)] = 1.0;
        f_j_e[(1, 1)] = 1.0;
        f_j_e[(2, 2)] = 1.0;
        // ω of joint 4: base z.
        f_j_e[(5, 3)] = 1.0;
        // ω of joint 5: x turned by q4.
        f_j_e[(3, 4)] = c4;
        f_j_e[(4, 4)] = s4;
        // ω of joint 6: the tool axis z_e.
        f_j_e[(3, 5)] = -s4 * c5;
        f_j_e[(4, 5)] = c4 * c5;
        f_j_e[(5, 5)] = s5;
        f_j_e
    }
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        e_j_e_from_f_j_e(&f_r_e(q), &self.f_j_e(q))
    }
}
