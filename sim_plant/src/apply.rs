//! When the real-time plant applies a command, as a joint servo drive does.
//!
//! - [`Apply::Arrival`] (default): between two publications the plant waits
//!   on the `command_event` listener (`ppoll` on its socket, or busy-polling
//!   the command subscriber for `--command-spin-us` after each publication;
//!   spinning the
//!   last `spin_ns` before the deadline); a command that arrives at t_rx
//!   ends the segment of the old set-point at t_rx (the joints are
//!   integrated with it up to t_rx) and starts the new one there.
//! - [`Apply::Latch`]: a command received is held until the latch instant
//!   of the cycle (the last publication + `offset_ns`); one received after
//!   that instant waits for the next cycle's latch.
//! - [`Apply::Tick`]: the command is taken at the next publication and
//!   applied over the whole period that ends there (the plant before the
//!   locked loop existed).
//!
//! Each applied command is stamped: its receipt (drained from the
//! subscriber) and its application (start of the segment it drives), so
//! that `servoctl bench` can split the latency into publication → receipt
//! → application. Lockstep does not come here: it steps whole periods
//! exactly as before, bit for bit.

use crate::io::{record_latency, PlantIo};
use crate::plant::Plant;
use crate::run_stats::RunStats;
use realtime::clock::now_ns;
use shm_types::JointVelocityCommand;
use std::time::Duration;

/// When a received command takes effect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Apply {
    /// When it arrives.
    #[default]
    Arrival,
    /// At a fixed offset after the cycle's publication, ns.
    Latch { offset_ns: u64 },
    /// At the next publication, over the whole period before it.
    Tick,
}

impl Apply {
    /// Parses `--apply`: `arrival`, `tick` or `latch:US` (µs after the publication).
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "arrival" => return Ok(Self::Arrival),
            "tick" => return Ok(Self::Tick),
            _ => {}
        }
        let us = s
            .strip_prefix("latch:")
            .and_then(|v| v.parse::<u64>().ok())
            .ok_or_else(|| format!("{s:?}: use arrival, tick or latch:US (e.g. latch:200)"))?;
        Ok(Self::Latch {
            offset_ns: us * 1_000,
        })
    }

    /// The name reports use.
    pub fn name(self) -> String {
        match self {
            Self::Arrival => "arrival".into(),
            Self::Tick => "tick".into(),
            Self::Latch { offset_ns } => format!("latch:{}", offset_ns / 1_000),
        }
    }
}

/// The plant's integration in segments between set-point changes.
#[derive(Debug, Clone, Copy)]
pub struct Segments {
    apply: Apply,
    /// Monotonic time up to which the joints are integrated, ns.
    integrated_ns: u64,
    /// Longest segment integrated at once (the watchdog), s.
    max_dt_s: f64,
    /// Latch: the newest command received, and when.
    held: Option<(JointVelocityCommand, u64)>,
    /// Latch: this cycle's latch instant, ns.
    latch_ns: u64,
}

impl Segments {
    pub fn new(apply: Apply, start_ns: u64, max_dt_s: f64) -> Self {
        Self {
            apply,
            integrated_ns: start_ns,
            max_dt_s,
            held: None,
            latch_ns: u64::MAX,
        }
    }

    /// Integrates the set-point in force up to `t_ns` (no step counted).
    fn advance_to(&mut self, plant: &mut Plant, t_ns: u64) {
        if t_ns > self.integrated_ns {
            let dt_s = ((t_ns - self.integrated_ns) as f64 * 1e-9).min(self.max_dt_s);
            plant.advance(None, dt_s);
            self.integrated_ns = t_ns;
        }
    }

    /// Integrates up to the publication at `now_ns` (the period's step).
    pub fn finish_period(&mut self, plant: &mut Plant, now_ns: u64) {
        let dt_s = (now_ns.saturating_sub(self.integrated_ns) as f64 * 1e-9).min(self.max_dt_s);
        plant.step(None, dt_s);
        self.integrated_ns = now_ns;
    }

    /// Starts a cycle published at `published_ns` (sets its latch instant).
    pub fn start_cycle(&mut self, published_ns: u64) {
        if let Apply::Latch { offset_ns } = self.apply {
            self.latch_ns = published_ns + offset_ns;
        }
    }

    /// A command received at `rx_ns`: applied now, held for the latch, or
    /// (tick) offered for the next step.
    pub fn receive(
        &mut self,
        plant: &mut Plant,
        cmd: &JointVelocityCommand,
        rx_ns: u64,
        stats: &mut RunStats,
    ) {
        record_latency(&mut stats.latency, cmd, rx_ns);
        if cmd.stamp_ns != 0 && cmd.stamp_ns <= rx_ns {
            stats.publish_to_receipt.record(rx_ns - cmd.stamp_ns);
        }
        match self.apply {
            Apply::Arrival => {
                self.advance_to(plant, rx_ns);
                self.take(plant, cmd, rx_ns, rx_ns, stats);
            }
            Apply::Tick => self.take(plant, cmd, rx_ns, rx_ns, stats),
            Apply::Latch { .. } => self.held = Some((*cmd, rx_ns)),
        }
    }

    /// Hands `cmd` to the plant, effective from `apply_ns`; counts its timing.
    fn take(
        &mut self,
        plant: &mut Plant,
        cmd: &JointVelocityCommand,
        rx_ns: u64,
        apply_ns: u64,
        stats: &mut RunStats,
    ) {
        if plant.receive_command(cmd).is_err() {
            return;
        }
        stats
            .receipt_to_apply
            .record(apply_ns.saturating_sub(rx_ns));
        if cmd.joint_stamp_ns != 0 && cmd.joint_stamp_ns <= apply_ns {
            stats
                .end_to_end_applied
                .record(apply_ns - cmd.joint_stamp_ns);
        }
    }

    /// Applies a held command whose latch instant has come.
    fn latch_due(&mut self, plant: &mut Plant, now_ns: u64, stats: &mut RunStats) {
        let Some((cmd, rx)) = self.held else { return };
        if now_ns < self.latch_ns || rx > self.latch_ns {
            return;
        }
        let at = self.latch_ns;
        self.held = None;
        self.advance_to(plant, at);
        self.take(plant, &cmd, rx, at, stats);
    }

    /// Latch: a command received after this cycle's latch waits for the next.
    fn next_wake(&self, deadline_ns: u64) -> u64 {
        match self.held {
            Some((_, rx)) if rx <= self.latch_ns => self.latch_ns.min(deadline_ns),
            _ => deadline_ns,
        }
    }
}

/// How the plant waits between two publications.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CycleWait {
    /// The next publication, ns.
    pub deadline_ns: u64,
    /// Spin on the clock this long before the deadline (0: sleep to it), ns.
    pub spin_ns: u64,
    /// Busy-poll for the cycle's command until this instant (the answer is
    /// due a few tens of µs after the publication; an event wake-up costs
    /// as much on a VM), then wait on the event. 0: never.
    pub poll_command_until_ns: u64,
}

/// Waits until the next publication, taking every command that arrives
/// meanwhile as `seg`'s mode says. In tick mode it only waits.
pub fn wait_applying(
    plant: &mut Plant,
    io: &mut PlantIo,
    seg: &mut Segments,
    w: CycleWait,
    stats: &mut RunStats,
) {
    let CycleWait {
        deadline_ns,
        spin_ns,
        poll_command_until_ns,
    } = w;
    if seg.apply == Apply::Tick {
        crate::wait::wait_until(deadline_ns, spin_ns);
        return;
    }
    let spin_from = deadline_ns.saturating_sub(spin_ns);
    let mut answered = false;
    loop {
        let now = now_ns();
        seg.latch_due(plant, now, stats);
        if now >= deadline_ns {
            return;
        }
        let wake = seg.next_wake(deadline_ns);
        let polling = !answered && now < poll_command_until_ns;
        if polling || (spin_ns > 0 && now >= spin_from) {
            core::hint::spin_loop();
        } else if wake > now {
            let until = wake.min(spin_from.max(now + 1));
            io.wait_for_command_event(Duration::from_nanos(until - now));
        }
        io.drain_commands(|cmd| {
            answered = true;
            let rx = now_ns();
            seg.receive(plant, cmd, rx, stats);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlantConfig;
    use shm_types::MAX_JOINTS;

    #[test]
    fn apply_modes_parse_and_bad_ones_name_the_choices() {
        assert_eq!(Apply::parse("arrival"), Ok(Apply::Arrival));
        assert_eq!(Apply::parse("tick"), Ok(Apply::Tick));
        assert_eq!(
            Apply::parse("latch:200"),
            Ok(Apply::Latch { offset_ns: 200_000 })
        );
        let e = Apply::parse("latch:-3").expect_err("negative offset");
        assert!(e.contains("latch:US"), "the error names the forms: {e}");
        assert_eq!(Apply::Latch { offset_ns: 200_000 }.name(), "latch:200");
    }

    fn command(dq0: f64) -> JointVelocityCommand {
        let mut dq = [0.0; MAX_JOINTS];
        dq[0] = dq0;
        JointVelocityCommand {
            dq,
            seq: 1,
            ..JointVelocityCommand::default()
        }
    }

    /// A plant that has held `dq0 = 0.1 rad/s` for a while.
    fn moving_plant() -> (Plant, Segments, RunStats) {
        let mut plant = Plant::new(PlantConfig::default()).expect("default plant");
        let mut seg = Segments::new(Apply::Arrival, 0, 0.01);
        let mut stats = RunStats::new();
        seg.receive(&mut plant, &command(0.1), 0, &mut stats);
        seg.finish_period(&mut plant, 1_000_000);
        (plant, seg, stats)
    }

    #[test]
    fn a_command_on_arrival_splits_the_period_between_the_old_and_the_new_set_point() {
        let (mut plant, mut seg, mut stats) = moving_plant();
        let q_start = plant.q()[0];
        // New set-point 0.3 rad/s arrives 250 µs into the next 1 ms period.
        seg.receive(&mut plant, &command(0.3), 1_250_000, &mut stats);
        seg.finish_period(&mut plant, 2_000_000);
        let moved = plant.q()[0] - q_start;
        let want = 0.1 * 250e-6 + 0.3 * 750e-6;
        assert!(
            (moved - want).abs() < 1e-12,
            "0.1 rad/s for 250 µs then 0.3 rad/s for 750 µs: moved {moved}, want {want}"
        );
        assert_eq!(
            stats.receipt_to_apply.count(),
            2,
            "each applied command is timed"
        );
    }

    #[test]
    fn a_latched_command_waits_for_the_latch_instant_of_its_cycle() {
        let (mut plant, _, mut stats) = moving_plant();
        let mut seg = Segments::new(Apply::Latch { offset_ns: 500_000 }, 1_000_000, 0.01);
        seg.start_cycle(1_000_000);
        let q_start = plant.q()[0];
        seg.receive(&mut plant, &command(0.3), 1_100_000, &mut stats);
        seg.latch_due(&mut plant, 1_400_000, &mut stats);
        assert_eq!(plant.q()[0], q_start, "nothing happens before the latch");
        seg.latch_due(&mut plant, 1_600_000, &mut stats);
        seg.finish_period(&mut plant, 2_000_000);
        let moved = plant.q()[0] - q_start;
        let want = 0.1 * 500e-6 + 0.3 * 500e-6;
        assert!(
            (moved - want).abs() < 1e-12,
            "old set-point up to the latch at 500 µs, the new one after: {moved} vs {want}"
        );
        assert_eq!(
            stats.receipt_to_apply.histogram().max() / 1_000,
            400,
            "received at 100 µs, applied at the latch at 500 µs"
        );
    }
}
