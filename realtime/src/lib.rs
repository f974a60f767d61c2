//! What a periodic real-time loop needs from Linux, in one place for every
//! process of the project (`servod`, `viper-sim`, `servoctl bench`'s bare
//! loop, `transport-bench`, the tests):
//!
//! - [`clock`]: CLOCK_MONOTONIC in ns (the clock of every `stamp_ns` on the
//!   wire) and sleeps to absolute deadlines, so work time never pushes the
//!   next tick back;
//! - [`options`]: SCHED_FIFO priority, CPU affinity, locked and pre-faulted
//!   memory — each one the system refuses degrades to a warning;
//! - [`stats`]: the HDR histogram every latency is recorded in, and its
//!   percentile summary.

pub mod clock;
pub mod options;
pub mod stats;
