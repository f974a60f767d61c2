//! The Franka Emika Panda from Franka's published modified (Craig) DH
//! parameters: the built-in seven-joint model, one redundant DOF under a
//! 6-DOF task. The URDF of `robots/panda/` describes the same frames
//! (`panda_link0` … `panda_link8`).
//!
//! | joint | a (m) | d (m) | α | θ |
//! |---|---|---|---|---|
//! | 1 | 0 | 0.333 | 0 | q1 |
//! | 2 | 0 | 0 | −π/2 | q2 |
//! | 3 | 0 | 0.316 | π/2 | q3 |
//! | 4 | 0.0825 | 0 | π/2 | q4 |
//! | 5 | −0.0825 | 0.384 | −π/2 | q5 |
//! | 6 | 0 | 0 | π/2 | q6 |
//! | 7 | 0.088 | 0 | π/2 | q7 |
//!
//! then d = 0.107 along z to the flange (`panda_link8`, the end-effector
//! frame e). Each row is the modified DH transform Rx(α) Tx(a) Rz(θ) Tz(d);
//! joint i turns about the z axis of frame i. The Jacobians are the
//! geometric ones of the flange origin. Limits and speeds from Franka's
//! datasheet ("Robot and interface specifications", FCI documentation).

use crate::robot::{e_j_e_from_f_j_e, revolute_f_j_e, Jacobian, JointKind, Robot, MAX_DOF};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Number of joints.
const DOF: usize = 7;

/// Flange offset along z of frame 7, m.
pub const D_FLANGE: f64 = 0.107;

/// (a, d, sin α, cos α) of the table in the module doc.
#[rustfmt::skip]
const DH: [[f64; 4]; DOF] = [
    [0.0,     0.333,  0.0,  1.0], // α = 0
    [0.0,     0.0,   -1.0,  0.0], // α = −π/2
    [0.0,     0.316,  1.0,  0.0], // α = π/2
    [0.0825,  0.0,    1.0,  0.0], // α = π/2
    [-0.0825, 0.384, -1.0,  0.0], // α = −π/2
    [0.0,     0.0,    1.0,  0.0], // α = π/2
    [0.088,   0.0,    1.0,  0.0], // α = π/2
];

/// Lower joint limits, rad (datasheet).
pub const Q_MIN: [f64; MAX_DOF] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
/// Upper joint limits, rad (datasheet).
pub const Q_MAX: [f64; MAX_DOF] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Maximum joint speeds, rad/s (datasheet).
pub const DQ_MAX: [f64; MAX_DOF] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
/// Franka's "ready" configuration (flange pointing down in front of the base), rad.
pub const Q_READY: [f64; MAX_DOF] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// Joint axes and points on them, flange pose; base frame.
struct Chain {
    z: [Vector3<f64>; DOF],
    p: [Vector3<f64>; DOF],
    f_r_e: Matrix3<f64>,
    f_t_e: Vector3<f64>,
}

fn chain(q: &[f64; MAX_DOF]) -> Chain {
    let mut r = Matrix3::identity();
    let mut t = Vector3::zeros();
    let mut z = [Vector3::zeros(); DOF];
    let mut p = [Vector3::zeros(); DOF];
    for (i, ([a, d, sa, ca], qi)) in DH.iter().zip(q.iter()).enumerate() {
        // Rx(α) Tx(a): the joint frame before its rotation.
        t += r.column(0) * *a;
        r *= Matrix3::new(1.0, 0.0, 0.0, 0.0, *ca, -sa, 0.0, *sa, *ca);
        z[i] = r.column(2).into_owned();
        p[i] = t;
        // Rz(θ) Tz(d).
        let (st, ct) = qi.sin_cos();
        r *= Matrix3::new(ct, -st, 0.0, st, ct, 0.0, 0.0, 0.0, 1.0);
        t += r.column(2) * *d;
    }
    let f_t_e = t + r.column(2) * D_FLANGE;
    Chain {
        z,
        p,
        f_r_e: r,
        f_t_e,
    }
}

/// The Panda with configurable joint limits and maximum speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaDh {
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
}

impl Default for PandaDh {
    /// The datasheet's limits and speeds.
    fn default() -> Self {
        Self {
            q_min: Q_MIN,
            q_max: Q_MAX,
            dq_max: DQ_MAX,
        }
    }
}

impl PandaDh {
    /// Flange → camera eMc: 5 cm along the tool axis, axes of the flange
    /// (the optical axis is the flange's z), as a wrist camera between the
    /// fingers would sit.
    pub fn e_m_c_default() -> Isometry3<f64> {
        Isometry3::translation(0.0, 0.0, 0.05)
    }
}

impl Robot for PandaDh {
    fn name(&self) -> &'static str {
        "panda_dh"
    }
    fn dof(&self) -> usize {
        DOF
    }
    fn joint_kind(&self, _i: usize) -> JointKind {
        JointKind::Revolute
    }
    crate::limits_from_fields!();
    fn f_m_e(&self, q: &[f64; MAX_DOF]) -> Isometry3<f64> {
        let c = chain(q);
        Isometry3::from_parts(
            Translation3::from(c.f_t_e),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(c.f_r_e)),
        )
    }
    /// Columns [z_i × (p_e − p_i); z_i] (all joints revolute).
    fn f_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        f_j_e_of(&chain(q))
    }
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        let c = chain(q);
        e_j_e_from_f_j_e(&c.f_r_e, &f_j_e_of(&c))
    }
}

fn f_j_e_of(c: &Chain) -> Jacobian {
    revolute_f_j_e(&c.z, &c.p, &c.f_t_e)
}
