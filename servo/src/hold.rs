//! `hold`: zero joint velocity, whatever the task. The safe scheme to park
//! the arm while keeping the loop, telemetry and requests alive.

use super::{norm, ControlLaw, LawError, ParamSpec, ParamTable, TickInput, TickReport};

pub const NAME: &str = "hold";

const SPECS: &[ParamSpec] = &[ParamSpec::real(
    "lambda",
    "1/s",
    "unused by hold (kept so `servoctl gain` works on every scheme)",
    0.0,
    0.0,
    0.0,
)];

/// The hold law: q̇ = 0.
pub struct HoldLaw {
    params: ParamTable,
}

impl HoldLaw {
    pub fn new() -> Self {
        Self {
            params: ParamTable::new(SPECS),
        }
    }
}

impl Default for HoldLaw {
    fn default() -> Self {
        Self::new()
    }
}

impl ControlLaw for HoldLaw {
    name_and_params!();

    fn compute(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError> {
        dq.fill(0.0);
        Ok(TickReport {
            error_norm: norm(input.task.e),
            ..TickReport::empty()
        })
    }
}
