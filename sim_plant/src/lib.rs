//! `sim_plant`: the plant of servod — an emulated Viper s850 servo interface
//! (joint velocity control with saturation, hard limits and a watchdog) and
//! its cameras (eye-in-hand view of a target, optional occluder, optional
//! eye-to-hand camera watching end-effector markers).
//!
//! The library runs in-process without IPC (`Plant`), for the daemon's tests
//! and experiments; the `viper-sim` binary puts it behind iceoryx2 (`io`,
//! `run`).
//!
//! - `config`: `PlantConfig`, the TOML configuration and its defaults.
//! - `servo`: velocity saturation and limit-respecting integration.
//! - `scene`: target, occluder, eye-to-hand camera; projections.
//! - `faults`: injected faults with their expiry.
//! - `plant`: `Plant`, tying them together; requests.
//! - `io`: the iceoryx2 ports and their QoS (`io::qos`).
//! - `run`: real-time and lockstep loops.
//! - `apply`: when the real-time plant applies a command (on arrival, at a
//!   latch offset, or at its tick).
//! - `latency`: HDR latency histograms.
//! - `camera`: the rendered eye-in-hand camera (`--camera-render`, `<ns>/image`).
//! - `frames`: the exact-feature camera at its own rate and latency.
//!
//! The clock, absolute sleeps and real-time options come from the `realtime`
//! crate, shared with `servod`.

pub mod apply;
pub mod camera;
pub mod config;
pub mod faults;
pub mod frames;
pub mod io;
pub mod latency;
pub mod plant;
pub mod run;
pub mod run_stats;
pub mod scene;
pub mod servo;
pub mod wait;

pub use config::{ConfigError, PlantConfig, RobotModel, TargetLayout};
pub use faults::FaultError;
pub use latency::{LatencyHistogram, LatencySummary};
pub use plant::{Outputs, Plant, PlantCounters, PlantError, RequestOutcome, Stamp};
pub use scene::Scene;
pub use servo::JointLimits;
