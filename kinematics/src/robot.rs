//! The `Robot` trait: one interface for every robot model.

use nalgebra::{Isometry3, Matrix6};

/// Largest number of joints of any model (columns of the Jacobians).
pub const MAX_DOF: usize = 6;

/// Kind of a joint: what its position means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Angle, rad.
    Revolute,
    /// Displacement, m.
    Prismatic,
}

/// A serial robot with at most `MAX_DOF` joints. Joint vectors are
/// `[f64; MAX_DOF]`; entries beyond `dof()` are ignored on input and zero
/// on output. Jacobian columns beyond `dof()` are zero.
pub trait Robot: Send + Sync {
    /// Model name as configurations spell it ("viper850", "gantry6", "cartesian2d").
    fn name(&self) -> &'static str;
    /// Number of joints in use.
    fn dof(&self) -> usize;
    fn joint_kind(&self, i: usize) -> JointKind;
    /// Lower hard joint limits.
    fn q_min(&self) -> [f64; MAX_DOF];
    /// Upper hard joint limits.
    fn q_max(&self) -> [f64; MAX_DOF];
    /// Maximum joint speeds (rad/s or m/s).
    fn dq_max(&self) -> [f64; MAX_DOF];
    /// Pose of the end-effector frame in the base (fixed) frame: fMe.
    fn f_m_e(&self, q: &[f64; MAX_DOF]) -> Isometry3<f64>;
    /// Jacobian in the base frame: (v, ω) of the end effector in frame f.
    fn f_j_e(&self, q: &[f64; MAX_DOF]) -> Matrix6<f64>;
    /// Jacobian in the end-effector frame: eJe = [fRe^T 0; 0 fRe^T] fJe.
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Matrix6<f64>;
}
