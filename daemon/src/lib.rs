//! servod: the real-time visual-servoing daemon (library part).
//!
//! - `control`: the control laws (pure, allocation-free).
//! - `task`: samples → the laws' inputs (features, Jacobians, constraints).
//! - `controller`: one tick and the client requests, without I/O or clock.
//! - `rt`: the periodic loop, clocks and real-time options.
//! - `io`: iceoryx2 ports.
//! - `robot`: the configured robot, loaded, and what a recording keeps of it.

pub mod config;
pub mod control;
pub mod controller;
pub mod instance;
pub mod io;
pub mod plausible;
pub mod record;
pub mod relations;
pub mod robot;
pub mod rt;
pub mod security;
pub mod shutdown;
pub mod task;
