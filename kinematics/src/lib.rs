//! Robot and camera models shared by the daemon and the plant.
//!
//! - `robot`: the `Robot` trait (forward kinematics, Jacobians, limits).
//! - `viper850`: the Adept Viper s850 as ViSP models it.
//! - `gantry`: the 6-DOF Cartesian robot of Marchand 1996 / Kermorgant 2011.
//! - `cartesian2d`: the 2-D Cartesian robot of Kermorgant 2014.
//! - `panda_dh`: the 7-joint Franka Panda from its DH parameters.
//! - `camera`: pinhole camera, perspective projection, intrinsics.
//! - `interaction`: interaction matrices (image point, PBVS t + θu).
//! - `urdf`: any serial arm from its URDF, between a base and a tip link.
//! - `spec`: `RobotSpec`, a built-in model's name or `urdf:FILE`.
//! - `twist`: velocity twist transforms (cVe), pose helpers (θu ↔ R, Rxyz)
//!   and the exponential map (integrating a twist).
//!
//! `camera_jacobian` (cJe = cVe eJe), `f_m_c` and `by_name` sit on top of
//! the trait in `robot`.
//!
//! All units SI: m, rad, s. Every function here is allocation-free, except
//! `robot::by_name` (boxes the model; start-up only).

pub mod camera;
pub mod cartesian2d;
pub mod gantry;
pub mod interaction;
pub mod panda_dh;
pub mod robot;
pub mod spec;
pub mod twist;
pub mod urdf;
pub mod viper850;

pub use camera::{Camera, ProjectedPoint};
pub use cartesian2d::Cartesian2d;
pub use gantry::Gantry6;
pub use panda_dh::PandaDh;
pub use robot::{
    by_name, camera_jacobian, f_m_c, Jacobian, JointKind, Robot, MAX_DOF, MAX_LINK_FRAMES,
    ROBOT_NAMES,
};
pub use spec::{RobotSpec, RobotSpecError};
pub use urdf::{UrdfError, UrdfRobot};
pub use viper850::Viper850;

pub use nalgebra;
