//! Robot and camera models shared by the daemon and the plant.
//!
//! - `robot`: the `Robot` trait (forward kinematics, Jacobians, limits).
//! - `viper850`: the Adept Viper s850 as ViSP models it.
//! - `gantry`: the 6-DOF Cartesian robot of Marchand 1996 / Kermorgant 2011.
//! - `cartesian2d`: the 2-D Cartesian robot of Kermorgant 2014.
//! - `camera`: pinhole camera, perspective projection, intrinsics.
//! - `interaction`: interaction matrices (image point, PBVS t + θu).
//! - `twist`: velocity twist transforms (cVe) and pose helpers (θu ↔ R).
//!
//! All units SI: m, rad, s. Every function here is allocation-free.

pub mod camera;
pub mod cartesian2d;
pub mod gantry;
pub mod interaction;
pub mod robot;
pub mod twist;
pub mod viper850;

pub use camera::{Camera, ProjectedPoint};
pub use cartesian2d::Cartesian2d;
pub use gantry::Gantry6;
pub use robot::{JointKind, Robot, MAX_DOF};
pub use viper850::Viper850;

pub use nalgebra;
