//! A validated command (`Action`) and what running it produced (`Outcome`).

use crate::cli::PlantAction;
use crate::{demo_plan, forward};
use client::output::{AckReport, DemoSummary, JointsReport, ParamRow, PlantReport, StatusReport};
use shm_types::ControlRequest;

/// A validated command, ready to run.
pub enum Action {
    Status,
    /// One request whose answer is only acknowledged.
    Ack {
        request: ControlRequest,
        what: &'static str,
    },
    Params {
        scheme: String,
    },
    Watch {
        rate_hz: Option<f64>,
        count: Option<u64>,
    },
    Joints,
    /// One `plant_control` request.
    Plant(PlantAction),
    Completions(clap_complete::Shell),
    Demo(demo_plan::DemoPlan),
    /// `bench`, `experiment`: run by a tool of their own.
    Forward(forward::ForwardPlan),
}

/// What a run produced, for `report`.
pub enum Outcome {
    Status(StatusReport),
    Ack(AckReport),
    Params(Vec<ParamRow>),
    Joints(JointsReport),
    Plant(PlantReport),
    Demo(DemoSummary),
    /// Already printed while running (watch, completions).
    Printed,
}
