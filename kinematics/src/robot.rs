//! The `Robot` trait: one interface for every robot model, plus the helpers
//! every user needs on top of it: the camera Jacobian cJe = cVe eJe and the
//! lookup of a model by its configuration name.

use crate::twist::velocity_twist;
use crate::{Cartesian2d, Gantry6, PandaDh, Viper850};
use nalgebra::{Isometry3, Matrix3, SMatrix, Vector3};

/// A robot as a configuration names it (a built-in name or `urdf:FILE`).
pub use crate::spec::{RobotSpec, RobotSpecError};

/// Largest number of joints of any model (columns of the Jacobians): seven,
/// the redundant arms of today's labs (Panda, iiwa, Gen3, xArm7).
pub const MAX_DOF: usize = 7;

/// A 6 × `MAX_DOF` Jacobian (v, ω rows; one column per joint, columns
/// beyond `dof()` zero).
pub type Jacobian = SMatrix<f64, 6, MAX_DOF>;

/// Most frames [`Robot::link_frames`] writes: the base, one per joint, the
/// end effector.
pub const MAX_LINK_FRAMES: usize = MAX_DOF + 2;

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
    fn f_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian;
    /// Jacobian in the end-effector frame: eJe = [fRe^T 0; 0 fRe^T] fJe.
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian;
    /// Poses in the base frame of the frames along the chain, to draw the
    /// arm: `out[0]` the base, then the frames the joints move, and last
    /// the end effector (equal to fMe). Returns how many were written.
    /// Allocation-free. By default only the base and fMe.
    fn link_frames(
        &self,
        q: &[f64; MAX_DOF],
        out: &mut [Isometry3<f64>; MAX_LINK_FRAMES],
    ) -> usize {
        out[0] = Isometry3::identity();
        out[1] = self.f_m_e(q);
        2
    }
}

/// Names `by_name` accepts, in the order of the documentation.
pub const ROBOT_NAMES: [&str; 4] = ["viper850", "gantry6", "cartesian2d", "panda_dh"];

/// The `Robot` limit accessors of a model that keeps its limits in the
/// fields `q_min`, `q_max` and `dq_max` (every built-in model, the URDF
/// chain, and servod's configured limits).
#[macro_export]
macro_rules! limits_from_fields {
    () => {
        fn q_min(&self) -> [f64; $crate::MAX_DOF] {
            self.q_min
        }
        fn q_max(&self) -> [f64; $crate::MAX_DOF] {
            self.q_max
        }
        fn dq_max(&self) -> [f64; $crate::MAX_DOF] {
            self.dq_max
        }
    };
}

/// The model a configuration names ("viper850", "gantry6", "cartesian2d"),
/// with its default limits; `None` for any other name (list them from
/// `ROBOT_NAMES` in the error). Allocates: call at start-up, not in the tick.
pub fn by_name(name: &str) -> Option<Box<dyn Robot>> {
    match name {
        "viper850" => Some(Box::new(Viper850::default())),
        "gantry6" => Some(Box::new(Gantry6::default())),
        "cartesian2d" => Some(Box::new(Cartesian2d::default())),
        "panda_dh" => Some(Box::new(PandaDh::default())),
        _ => None,
    }
}

/// Jacobian of the camera twist in the camera frame: cJe = cVe eJe, with
/// cVe the velocity twist transform of cMe = eMc⁻¹, so that v_c = cJe q̇.
/// Allocation-free.
pub fn camera_jacobian<R: Robot + ?Sized>(
    robot: &R,
    q: &[f64; MAX_DOF],
    e_m_c: &Isometry3<f64>,
) -> Jacobian {
    velocity_twist(&e_m_c.inverse()) * robot.e_j_e(q)
}

/// Pose of the camera in the base frame: fMc = fMe(q) · eMc.
pub fn f_m_c<R: Robot + ?Sized>(
    robot: &R,
    q: &[f64; MAX_DOF],
    e_m_c: &Isometry3<f64>,
) -> Isometry3<f64> {
    robot.f_m_e(q) * e_m_c
}

/// eJe = [fReᵀ 0; 0 fReᵀ] fJe, shared by the models.
pub(crate) fn e_j_e_from_f_j_e(f_r_e: &Matrix3<f64>, f_j_e: &Jacobian) -> Jacobian {
    let e_r_f = f_r_e.transpose();
    let mut e_j_e = Jacobian::zeros();
    e_j_e
        .fixed_view_mut::<3, MAX_DOF>(0, 0)
        .copy_from(&(e_r_f * f_j_e.fixed_view::<3, MAX_DOF>(0, 0)));
    e_j_e
        .fixed_view_mut::<3, MAX_DOF>(3, 0)
        .copy_from(&(e_r_f * f_j_e.fixed_view::<3, MAX_DOF>(3, 0)));
    e_j_e
}

/// fJe of a chain of revolute joints: column i is [z_i × (p_e − p_i); z_i]
/// for the axis z_i through p_i (base frame), p_e the end-effector origin.
pub(crate) fn revolute_f_j_e(
    z: &[Vector3<f64>],
    p: &[Vector3<f64>],
    p_e: &Vector3<f64>,
) -> Jacobian {
    let mut f_j_e = Jacobian::zeros();
    for (i, (z, p)) in z.iter().zip(p.iter()).enumerate().take(MAX_DOF) {
        let v = z.cross(&(p_e - p));
        f_j_e.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
        f_j_e.fixed_view_mut::<3, 1>(3, i).copy_from(z);
    }
    f_j_e
}
