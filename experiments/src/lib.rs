//! In-process lockstep simulation: the plant (`sim_plant::Plant`) and the
//! daemon's controller (`daemon::controller::Controller`) stepped together,
//! without IPC, exactly as the lockstep processes do — the same code, the
//! same samples, the same commands. Closed-loop tests, the papers'
//! experiments and the soak test run on it.

pub mod plot;
pub mod sim;

pub use sim::{Outcome, Sim, SimConfig, StepRow};
pub mod figures;
pub mod report;
pub mod scenarios;
