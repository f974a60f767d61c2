//! The two loops of `viper-sim`.
//!
//! - Real time: every period on absolute CLOCK_MONOTONIC deadlines, publish
//!   both samples of the same instant, notify `sample_event`, serve
//!   `plant_control`; between publications, apply each command as it
//!   arrives (`apply`: or at a latch offset, or at the next tick).
//! - Lockstep: publish sample k, wait for the command answering it
//!   (`joint_seq == k`), step exactly one period, publish k + 1. While
//!   waiting, republish sample k every 5 ms and serve requests; simulated
//!   time stops, so the watchdog (simulated time) never trips.
//!
//! During a joint dropout the lockstep plant cannot be answered, so it steps
//! without a command once per period of wall time (see `dropout_step_due`).
//!
//! Seqs start at 1 (0 means "no sample" in a command). In lockstep seq
//! k = 1 + steps + teleports: a teleport publishes a fresh sample under a new
//! seq, so a command computed from the old joints is never applied.
//!
//! The real-time loop waits by sleeping to the deadline, or by sleeping until
//! `spin_ns` before it and spinning (`RunLimits::spin_ns`). A benchmark may
//! restart the measurement (`RunStats::reset`) through a flag checked once
//! per tick, so the statistics cover only its window.

use crate::apply::{self, Apply, Segments};
use crate::io::{record_latency, PlantIo};
use crate::latency::HistogramExport;
use crate::plant::{Outputs, Plant, Stamp};
pub use crate::run_stats::RunStats;
use realtime::clock::now_ns;
use realtime::options::RtGrant;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Lockstep: republish the pending sample this often (wall time), ns.
pub const REPUBLISH_NS: u64 = 5_000_000;
/// Lockstep: longest wait for a command between checks.
pub const LOCKSTEP_POLL: Duration = Duration::from_micros(50);
/// Reporter period (counters logged at debug level), ns.
const REPORT_NS: u64 = 1_000_000_000;

/// When to stop, and how the real-time loop waits.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunLimits {
    /// Wall-clock run time, s.
    pub duration_s: Option<f64>,
    /// Lockstep only: simulated run time, s.
    pub sim_duration_s: Option<f64>,
    /// Real time: sleep until this long before each deadline, then spin on
    /// the clock (0 = sleep to the deadline), ns.
    pub spin_ns: u64,
    /// Real time: when a received command takes effect.
    pub apply: Apply,
    /// Real time: busy-poll for the command this long after each
    /// publication before waiting on the event (0 = the event only), ns.
    pub command_spin_ns: u64,
}

/// Format tag of `PlantRunReport`.
pub const RUN_REPORT_FORMAT: &str = "viper-sim-run/1";

/// What `viper-sim --latency-out FILE` writes on exit (JSON): the run's
/// statistics since start or since the last measurement restart (SIGUSR1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantRunReport {
    /// `RUN_REPORT_FORMAT`.
    pub format: String,
    pub lockstep: bool,
    pub ticks: u64,
    pub missed_deadlines: u64,
    pub worst_wake_late_ns: u64,
    pub stale_commands: u64,
    /// End-to-end latency: command arrival in the plant − `joint_stamp_ns`
    /// of the sample it was computed from.
    pub end_to_end_ns: HistogramExport,
    /// Real time: the plant's own wake-up time − deadline.
    pub wake_late_ns: HistogramExport,
    /// Real time: when commands take effect (`apply::Apply::name`).
    pub apply: String,
    /// Real time: command receipt − its publication stamp.
    pub publish_to_receipt_ns: HistogramExport,
    /// Real time: command application − its receipt.
    pub receipt_to_apply_ns: HistogramExport,
    /// Real time: command application − `joint_stamp_ns` of its sample.
    pub end_to_end_applied_ns: HistogramExport,
    /// Real-time options of the plant.
    pub rt: RtGrant,
    /// Plant counters since start (not restarted by SIGUSR1).
    pub commands_applied: u64,
    pub commands_rejected: u64,
    pub watchdog_trips: u64,
}

impl PlantRunReport {
    pub fn new(
        stats: &RunStats,
        plant: &Plant,
        rt: &RtGrant,
        lockstep: bool,
        apply: Apply,
    ) -> Self {
        let c = plant.counters();
        Self {
            format: RUN_REPORT_FORMAT.into(),
            lockstep,
            ticks: stats.ticks,
            missed_deadlines: stats.missed_deadlines,
            worst_wake_late_ns: stats.worst_wake_late_ns,
            stale_commands: stats.stale_commands,
            end_to_end_ns: stats.latency.export(),
            wake_late_ns: stats.wake_late.export(),
            apply: apply.name(),
            publish_to_receipt_ns: stats.publish_to_receipt.export(),
            receipt_to_apply_ns: stats.receipt_to_apply.export(),
            end_to_end_applied_ns: stats.end_to_end_applied.export(),
            rt: rt.clone(),
            commands_applied: c.commands_applied,
            commands_rejected: c.commands_rejected,
            watchdog_trips: c.watchdog_trips,
        }
    }
}

struct Clock {
    start_ns: u64,
    end_ns: Option<u64>,
    next_report_ns: u64,
}

impl Clock {
    fn new(limits: &RunLimits) -> Self {
        let start_ns = now_ns();
        let end_ns = limits
            .duration_s
            .map(|d| start_ns.saturating_add((d.max(0.0) * 1e9) as u64));
        Self {
            start_ns,
            end_ns,
            next_report_ns: start_ns + REPORT_NS,
        }
    }

    fn expired(&self, now: u64) -> bool {
        matches!(self.end_ns, Some(end) if now >= end)
    }

    fn report(&mut self, now: u64, plant: &Plant, io: &PlantIo, stats: &RunStats) {
        if now < self.next_report_ns {
            return;
        }
        self.next_report_ns = now + REPORT_NS;
        tracing::debug!(
            uptime_s = (now - self.start_ns) as f64 * 1e-9,
            ticks = stats.ticks,
            missed = stats.missed_deadlines,
            counters = ?plant.counters(),
            io = ?io.counters,
            "plant running"
        );
    }
}

/// Real-time loop until `stop` or the wall-clock limit. When `restart` is
/// found set (it is cleared), the statistics start anew from that tick.
pub fn run_realtime(
    plant: &mut Plant,
    io: &mut PlantIo,
    limits: &RunLimits,
    stop: &AtomicBool,
    restart: &AtomicBool,
) -> RunStats {
    let mut stats = RunStats::new();
    let mut clock = Clock::new(limits);
    let period_ns = (plant.period_s() * 1e9).round().max(1.0) as u64;
    let max_dt_s = plant.config().watchdog_s.max(plant.period_s());
    let mut next = clock.start_ns;
    let mut seg = Segments::new(limits.apply, clock.start_ns, max_dt_s);
    let mut seq = 0;
    let mut poll_command_until_ns = 0;
    while !stop.load(Ordering::Relaxed) {
        let wait = apply::CycleWait {
            deadline_ns: next,
            spin_ns: limits.spin_ns,
            poll_command_until_ns,
        };
        apply::wait_applying(plant, io, &mut seg, wait, &mut stats);
        let now = now_ns();
        if clock.expired(now) {
            break;
        }
        if restart.swap(false, Ordering::Relaxed) {
            stats.reset();
        }
        let late = now.saturating_sub(next);
        stats.worst_wake_late_ns = stats.worst_wake_late_ns.max(late);
        stats.wake_late.record(late);
        // Tick mode takes its commands here; the others, those that came
        // without an event, at this instant.
        io.drain_commands(|cmd| seg.receive(plant, cmd, now, &mut stats));
        seg.finish_period(plant, now);
        seq += 1;
        let out = plant.sample(Stamp { seq, stamp_ns: now });
        io.publish(&out);
        io.capture(plant, seq, now);
        if limits.command_spin_ns > 0 {
            poll_command_until_ns = now_ns() + limits.command_spin_ns;
        }
        seg.start_cycle(now);
        io.serve_requests(plant);
        stats.ticks += 1;
        clock.report(now, plant, io, &stats);
        next += period_ns;
        while next <= now {
            next += period_ns;
            stats.missed_deadlines += 1;
        }
    }
    stats
}

/// What the lockstep loop is waiting for.
struct Pending {
    seq: u64,
    out: Outputs,
    created_ns: u64,
    published_ns: u64,
}

impl Pending {
    fn publish(plant: &mut Plant, io: &mut PlantIo, seq: u64) -> Self {
        let now = now_ns();
        let out = plant.sample(Stamp { seq, stamp_ns: now });
        io.publish(&out);
        io.capture(plant, seq, now);
        Self {
            seq,
            out,
            created_ns: now,
            published_ns: now,
        }
    }
}

/// Lockstep loop until `stop`, the wall-clock or the simulated-time limit.
pub fn run_lockstep(
    plant: &mut Plant,
    io: &mut PlantIo,
    limits: &RunLimits,
    stop: &AtomicBool,
) -> RunStats {
    plant.set_lockstep(true);
    let mut stats = RunStats::new();
    let mut clock = Clock::new(limits);
    let period_ns = (plant.period_s() * 1e9).round() as u64;
    let sim_end_ns = limits.sim_duration_s.map(|d| (d.max(0.0) * 1e9) as u64);
    let mut pending = Pending::publish(plant, io, 1);
    while !stop.load(Ordering::Relaxed) {
        let now = now_ns();
        if clock.expired(now) || matches!(sim_end_ns, Some(end) if plant.time_ns() >= end) {
            break;
        }
        if io.serve_requests(plant) {
            pending = Pending::publish(plant, io, pending.seq + 1);
        }
        let step = match pending.out.joint {
            Some(_) => answered(plant, io, pending.seq, &mut stats),
            None => dropout_step_due(io, &pending, now, period_ns, &mut stats),
        };
        if step {
            plant.step(None, plant.period_s());
            stats.ticks += 1;
            pending = Pending::publish(plant, io, pending.seq + 1);
            continue;
        }
        if now.saturating_sub(pending.published_ns) >= REPUBLISH_NS {
            io.publish(&pending.out);
            pending.published_ns = now;
            stats.republished += 1;
        }
        clock.report(now, plant, io, &stats);
        io.wait_for_command_event(LOCKSTEP_POLL);
    }
    stats
}

/// Joint dropout in lockstep: no joint state was published, so no command
/// can answer it. The plant then steps without a command once per period of
/// wall time, ignoring every command (counted stale), which keeps the run
/// deterministic and lets the fault expire in simulated time.
fn dropout_step_due(
    io: &mut PlantIo,
    pending: &Pending,
    now: u64,
    period_ns: u64,
    stats: &mut RunStats,
) -> bool {
    io.drain_commands(|_| stats.stale_commands += 1);
    now.saturating_sub(pending.created_ns) >= period_ns
}

/// Drains the commands; true when one answered sample `seq`. A valid answer
/// is handed to the plant; an invalid one is counted there and the step
/// then runs as if no command had come.
fn answered(plant: &mut Plant, io: &mut PlantIo, seq: u64, stats: &mut RunStats) -> bool {
    let mut found = false;
    let now = now_ns();
    io.drain_commands(|cmd| {
        if cmd.joint_seq != seq {
            stats.stale_commands += 1;
            return;
        }
        record_latency(&mut stats.latency, cmd, now);
        let _ = plant.receive_command(cmd);
        found = true;
    });
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reset_starts_the_statistics_anew() {
        let mut s = RunStats::new();
        s.ticks = 10;
        s.missed_deadlines = 2;
        s.worst_wake_late_ns = 5_000;
        s.latency.record(1_000);
        s.wake_late.record(2_000);
        s.reset();
        assert_eq!(
            (s.ticks, s.missed_deadlines, s.worst_wake_late_ns),
            (0, 0, 0),
            "counters back to zero"
        );
        assert_eq!(
            s.latency.count() + s.wake_late.count(),
            0,
            "histograms emptied"
        );
    }
}
