//! The 2-D Cartesian robot of Kermorgant & Chaumette 2014 (its simulation
//! section): two prismatic joints moving a point in the plane (x, y).

use crate::robot::{JointKind, Robot, MAX_DOF};
use nalgebra::{Isometry3, Matrix6};

#[derive(Debug, Clone, PartialEq)]
pub struct Cartesian2d {
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
}

impl Default for Cartesian2d {
    fn default() -> Self {
        todo!()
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
