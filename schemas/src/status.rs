//! `servoctl status --json`, also the body of the bridge's Zenoh status
//! reply (`servod/<ns>/status`). Non-finite numbers become `null` here: this
//! record is read by scripts, not advertised to a viewer.

use crate::names::{fault_names, rt_names};
use serde::Serialize;
use shm_types::StatusSnapshot;

/// `servoctl status --json`.
#[derive(Debug, Clone, Serialize)]
pub struct StatusReport {
    pub namespace: String,
    pub pid: u32,
    pub uptime_s: f64,
    pub scheme: String,
    pub fault_bits: u32,
    pub faults: Vec<&'static str>,
    pub lockstep: bool,
    pub ticks: u64,
    pub period_ms: f64,
    pub missed_deadlines: u64,
    pub worst_compute_us: f64,
    pub rejected_samples: u64,
    pub fault_ticks: u64,
    pub lambda_per_s: f64,
    pub error_norm: f64,
    pub error_px: f64,
    pub rt_requested: Vec<&'static str>,
    pub rt_granted: Vec<&'static str>,
    pub target_translation_m: [f64; 3],
    pub target_thetau_rad: [f64; 3],
    /// "clock", "locked", "locked-spin" or "lockstep".
    pub timing: &'static str,
    /// Last tick's wake-up minus the stamp of its joint sample, µs.
    pub phase_us: f64,
    /// Ticks started by a sample / by their deadline, since start.
    pub sample_ticks: u64,
    pub deadline_ticks: u64,
}

impl StatusReport {
    pub fn new(namespace: &str, s: &StatusSnapshot) -> Self {
        Self {
            namespace: namespace.to_string(),
            pid: s.pid,
            uptime_s: s.uptime_ns as f64 * 1e-9,
            scheme: s.scheme.to_string(),
            fault_bits: s.fault,
            faults: fault_names(s.fault),
            lockstep: s.lockstep != 0,
            ticks: s.ticks,
            period_ms: s.period_ns as f64 * 1e-6,
            missed_deadlines: s.missed_deadlines,
            worst_compute_us: s.worst_compute_ns as f64 * 1e-3,
            rejected_samples: s.rejected_samples,
            fault_ticks: s.fault_ticks,
            lambda_per_s: s.lambda,
            error_norm: s.error_norm,
            error_px: s.error_px,
            rt_requested: rt_names(s.rt_requested),
            rt_granted: rt_names(s.rt_granted),
            target_translation_m: [s.target[0], s.target[1], s.target[2]],
            target_thetau_rad: [s.target[3], s.target[4], s.target[5]],
            timing: shm_types::timing_mode::name(s.timing_mode),
            phase_us: s.phase_ns as f64 * 1e-3,
            sample_ticks: s.sample_ticks,
            deadline_ticks: s.deadline_ticks,
        }
    }
}
