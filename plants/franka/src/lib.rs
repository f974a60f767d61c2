//! `franka_plant`: servod's plant for a Franka arm (FR3, FCI v10), on the
//! pure-Rust FCI client `franka-rs`. The `franka-plant` binary connects to
//! the robot by host name, runs the FCI joint-velocity loop and speaks the
//! plant contract (docs/plant-interface.md) on one namespace.
//!
//! - `limits`: the published FR3 limits and the share of them used;
//! - `shaper`: the acceleration- and jerk-limited command shaper;
//! - `command`: servod's newest valid command and the watchdog;
//! - `io`: the iceoryx2 ports;
//! - `arm`: the FCI loop and its modes (idle, moving, stopping);
//! - `stats`: the loop's own timing figures.

pub mod arm;
pub mod command;
pub mod io;
pub mod limits;
pub mod shaper;
pub mod stats;
