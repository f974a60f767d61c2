//! The 2-D Cartesian robot of Kermorgant & Chaumette 2014 (its simulation
//! section): two prismatic joints moving a point in the plane (x, y).
//!
//! fMe = Trans(q1, q2, 0), rotation the identity; the task Jacobian of the
//! position is I₂ (Kermorgant 2014, eq. 45). The paper's example runs from
//! x0 = (0, 4) m to x1 = (−2, 0) or x2 = (2, 0) m past a wall, so the default
//! limits, ±10 m on both joints, never bind there; default speed 1 m/s.
//! Entries 2.. of q are ignored; of the limits, zero.

use crate::robot::{Jacobian, JointKind, Robot, MAX_DOF};
use nalgebra::Isometry3;

/// Default joint range: [−10, 10] m on q1 and q2.
pub const Q_RANGE_DEFAULT_M: f64 = 10.0;
/// Default maximum speed of q1 and q2, m/s.
pub const DQ_MAX_DEFAULT_M_S: f64 = 1.0;

/// The 2-D Cartesian robot with configurable limits and maximum speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Cartesian2d {
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
}

impl Default for Cartesian2d {
    /// ±`Q_RANGE_DEFAULT_M` and `DQ_MAX_DEFAULT_M_S` on q1, q2; zero beyond.
    fn default() -> Self {
        let r = Q_RANGE_DEFAULT_M;
        let v = DQ_MAX_DEFAULT_M_S;
        Self {
            q_min: [-r, -r, 0.0, 0.0, 0.0, 0.0, 0.0],
            q_max: [r, r, 0.0, 0.0, 0.0, 0.0, 0.0],
            dq_max: [v, v, 0.0, 0.0, 0.0, 0.0, 0.0],
        }
    }
}

impl Robot for Cartesian2d {
    fn name(&self) -> &'static str {
        "cartesian2d"
    }
    fn dof(&self) -> usize {
        2
    }
    fn joint_kind(&self, _i: usize) -> JointKind {
        JointKind::Prismatic
    }
    crate::limits_from_fields!();
    fn f_m_e(&self, q: &[f64; MAX_DOF]) -> Isometry3<f64> {
        Isometry3::translation(q[0], q[1], 0.0)
    }
    /// Rows vx, vy are the identity on q1, q2; everything else zero.
    fn f_j_e(&self, _q: &[f64; MAX_DOF]) -> Jacobian {
        let mut f_j_e = Jacobian::zeros();
        f_j_e[(0, 0)] = 1.0;
        f_j_e[(1, 1)] = 1.0;
        f_j_e
    }
    /// fRe = I, so eJe = fJe.
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        self.f_j_e(q)
    }
}
