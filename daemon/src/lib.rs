//! servod: the real-time visual-servoing daemon (library part).
//!
//! The control laws and the task builder are the `servo` crate.
//! - `wire_task`: wire samples → servo's task builder (robot models by code).
//! - `controller`: one tick and the client requests, without I/O or clock.
//! - `rt`: the periodic loop, clocks and real-time options.
//! - `io`: iceoryx2 ports.
//! - `robot`: the configured robot, loaded, and what a recording keeps of it.

pub mod config;
pub mod controller;
pub mod instance;
pub mod io;
pub mod limited;
pub mod param_value;
pub mod plausible;
pub mod record;
pub mod relations;
pub mod robot;
pub mod rt;
pub mod security;
pub mod shutdown;
pub mod wire_task;
