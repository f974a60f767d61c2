//! The Adept Viper s850 as ViSP models it (vpViper850): standard DH, metres.
//!
//! | joint | a (m) | d (m) | α | θ |
//! |---|---|---|---|---|
//! | 1 | a1 = 0.075 | d1 = 0.335 | −π/2 | q1 |
//! | 2 | a2 = 0.365 | 0 | 0 | q2 |
//! | 3 | a3 = 0.090 | 0 | −π/2 | q3 − π |
//! | 4 | 0 | d4 = 0.405 | π/2 | q4 |
//! | 5 | 0 | 0 | −π/2 | q5 |
//! | 6 | 0 | 0 | 0 | q6 − π |
//!
//! then d6 = 0.1816 along z to the tool-changer flange (the end-effector frame e).

use crate::robot::{JointKind, Robot, MAX_DOF};
use nalgebra::{Isometry3, Matrix6};

/// The Viper s850 with configurable joint limits and maximum speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Viper850 {
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
}

impl Default for Viper850 {
    /// ViSP's limits: J1 ±170°, J2 [−190°, 45°], J3 [−29°, 256°], J4 ±190°,
    /// J5 ±120°, J6 ±360°.
    fn default() -> Self {
        todo!()
    }
}

impl Viper850 {
    /// End-effector → default camera transform eMc: t = (−0.0456, −0.0013,
    /// 0.001) m, R = Rxyz(0.15°, 1.28°, −90.8°).
    pub fn e_m_c_default() -> Isometry3<f64> {
        todo!()
    }
}

impl Robot for Viper850 {
    fn name(&self) -> &'static str {
        "viper850"
    }
    fn dof(&self) -> usize {
        6
    }
    fn joint_kind(&self, _i: usize) -> JointKind {
        JointKind::Revolute
    }
    fn q_min(&self) -> [f64; MAX_DOF] {
        self.q_min
    }
    fn q_max(&self) -> [f64; MAX_DOF] {
        self.q_max
    }
    fn dq_max(&self) -> [f64; MAX_DOF] {
        self.dq_max
    }
    fn f_m_e(&self, q: &[f64; MAX_DOF]) -> Isometry3<f64> {
        todo!()
    }
    fn f_j_e(&self, q: &[f64; MAX_DOF]) -> Matrix6<f64> {
        todo!()
    }
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Matrix6<f64> {
        todo!()
    }
}
