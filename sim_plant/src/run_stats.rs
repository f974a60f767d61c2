//! `RunStats`: what a plant run measured (ticks, deadlines, latencies),
//! shared by the run loops and the command application.

use crate::latency::LatencyHistogram;

/// What a run measured.
#[derive(Debug, Clone)]
pub struct RunStats {
    /// Loop iterations that published a sample (real time) or steps (lockstep).
    pub ticks: u64,
    /// Real time: deadlines passed without a tick (the loop woke too late).
    pub missed_deadlines: u64,
    /// Real time: worst wake-up delay after a deadline, ns.
    pub worst_wake_late_ns: u64,
    /// Lockstep: commands whose `joint_seq` answered another sample.
    pub stale_commands: u64,
    /// Lockstep: republications of a pending sample.
    pub republished: u64,
    /// Command latency: arrival − `joint_stamp_ns` of its sample.
    pub latency: LatencyHistogram,
    /// Real time: receipt − the command's publication stamp.
    pub publish_to_receipt: LatencyHistogram,
    /// Real time: application − receipt of each applied command.
    pub receipt_to_apply: LatencyHistogram,
    /// Real time: application − `joint_stamp_ns` of its sample.
    pub end_to_end_applied: LatencyHistogram,
    /// Real time: wake-up time − deadline of every tick.
    pub wake_late: LatencyHistogram,
}

impl RunStats {
    pub(crate) fn new() -> Self {
        Self {
            ticks: 0,
            missed_deadlines: 0,
            worst_wake_late_ns: 0,
            stale_commands: 0,
            republished: 0,
            latency: LatencyHistogram::new(),
            publish_to_receipt: LatencyHistogram::new(),
            receipt_to_apply: LatencyHistogram::new(),
            end_to_end_applied: LatencyHistogram::new(),
            wake_late: LatencyHistogram::new(),
        }
    }

    /// Starts the measurement anew (counters and histograms); allocates nothing.
    pub fn reset(&mut self) {
        self.ticks = 0;
        self.missed_deadlines = 0;
        self.worst_wake_late_ns = 0;
        self.stale_commands = 0;
        self.republished = 0;
        self.latency.reset();
        self.publish_to_receipt.reset();
        self.receipt_to_apply.reset();
        self.end_to_end_applied.reset();
        self.wake_late.reset();
    }
}
