//! `virtual_camera`: an eye-in-hand camera for rigs whose plant publishes
//! joint states only (a real arm's plant, `franka-plant` against
//! franka-sim). It reads `joint_state`, and at a configurable camera rate
//! and latency publishes the exact features of a target on `sensor`, as
//! viper-sim's camera computes them (`sim_plant::Scene`: the URDF chain,
//! the camera mount eMc and the target of a viper-sim configuration).
//!
//! - `camera`: the scene and its exact observation;
//! - `exposure`: which joint samples are exposures, and when each frame is
//!   published (rate, latency);
//! - `io`: the iceoryx2 ports.

pub mod camera;
pub mod exposure;
pub mod io;
