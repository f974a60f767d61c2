//! The 6-DOF Cartesian (gantry) robot simulated by Marchand et al. 1996 and
//! Kermorgant & Chaumette 2011: three prismatic joints (x, y, z) then three
//! revolute joints. Limits from Marchand 1996, Tables 1–2.

use crate::robot::{JointKind, Robot, MAX_DOF};
use nalgebra::{Isometry3, Matrix6};

#[derive(Debug, Clone, PartialEq)]
pub struct Gantry6 {
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
}

impl Default for Gantry6 {
    fn default() -> Self {
        todo!()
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
