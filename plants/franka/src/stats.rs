//! What the FCI loop measures about itself, all on CLOCK_MONOTONIC:
//!
//! - *cycles* (robot states answered in a motion) and *missed cycles*: the
//!   robot's own clock (`RobotState::time`) advanced by more than 1 ms
//!   between two states we answered (k ms → k − 1 missed);
//! - the robot's `control_command_success_rate` (its share of the last
//!   cycles whose command arrived in time), min and mean;
//! - *work*: state received → command written, per cycle;
//! - *sample → command*: the joint sample's stamp (this plant's, at receipt)
//!   → the write of a command computed from it; *answered in cycle* counts
//!   the cycles whose written command answered that very cycle's sample.

use crate::command::Target;
use hdrhistogram::Histogram;
use realtime::stats::{new_histogram, Distribution, HIGHEST_NS};
use serde::Serialize;

/// The running figures.
pub struct CycleStats {
    pub cycles: u64,
    pub idle_cycles: u64,
    pub missed: u64,
    pub longest_gap_ms: f64,
    pub motions: u64,
    pub recoveries: u64,
    pub estops: u64,
    pub answered_in_cycle: u64,
    pub watchdog_cycles: u64,
    success_min: f64,
    success_sum: f64,
    work: Histogram<u64>,
    sample_to_command: Histogram<u64>,
}

impl Default for CycleStats {
    fn default() -> Self {
        Self {
            cycles: 0,
            idle_cycles: 0,
            missed: 0,
            longest_gap_ms: 0.0,
            motions: 0,
            recoveries: 0,
            estops: 0,
            answered_in_cycle: 0,
            watchdog_cycles: 0,
            success_min: 1.0,
            success_sum: 0.0,
            work: new_histogram(),
            sample_to_command: new_histogram(),
        }
    }
}

/// The report written on exit (`--stats-out`).
#[derive(Debug, Serialize)]
pub struct StatsReport {
    pub cycles: u64,
    pub idle_cycles: u64,
    pub missed_cycles: u64,
    pub longest_gap_ms: f64,
    pub motions: u64,
    pub recoveries: u64,
    pub estops: u64,
    pub answered_in_cycle: u64,
    pub watchdog_cycles: u64,
    pub success_rate_min: f64,
    pub success_rate_mean: f64,
    pub work_ns: Distribution,
    pub sample_to_command_ns: Distribution,
}

impl CycleStats {
    /// Records one answered motion cycle.
    pub fn record_cycle(
        &mut self,
        rs: &franka::RobotState,
        period_s: f64,
        t_read: u64,
        t_write: u64,
        target: &Target,
        answered: bool,
    ) {
        self.cycles += 1;
        // The first cycle of a motion has period 0.
        if period_s > 0.0 {
            let ms = (period_s * 1e3).round();
            if ms > 1.0 {
                self.missed += ms as u64 - 1;
            }
            self.longest_gap_ms = self.longest_gap_ms.max(period_s * 1e3);
        }
        let rate = rs.control_command_success_rate;
        if rate.is_finite() && self.cycles > 100 {
            // The robot's window needs to fill before its rate means anything.
            self.success_min = self.success_min.min(rate);
        }
        self.success_sum += if rate.is_finite() { rate } else { 0.0 };
        self.answered_in_cycle += u64::from(answered);
        self.watchdog_cycles += u64::from(target.watchdog);
        let _ = self
            .work
            .record(t_write.saturating_sub(t_read).clamp(1, HIGHEST_NS));
        if target.joint_stamp_ns != 0 && target.joint_stamp_ns <= t_write {
            let d = (t_write - target.joint_stamp_ns).clamp(1, HIGHEST_NS);
            let _ = self.sample_to_command.record(d);
        }
    }

    pub fn report(&self) -> StatsReport {
        StatsReport {
            cycles: self.cycles,
            idle_cycles: self.idle_cycles,
            missed_cycles: self.missed,
            longest_gap_ms: self.longest_gap_ms,
            motions: self.motions,
            recoveries: self.recoveries,
            estops: self.estops,
            answered_in_cycle: self.answered_in_cycle,
            watchdog_cycles: self.watchdog_cycles,
            success_rate_min: if self.cycles > 100 {
                self.success_min
            } else {
                f64::NAN
            },
            success_rate_mean: if self.cycles > 0 {
                self.success_sum / self.cycles as f64
            } else {
                f64::NAN
            },
            work_ns: Distribution::of(&self.work),
            sample_to_command_ns: Distribution::of(&self.sample_to_command),
        }
    }
}
