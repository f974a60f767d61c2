//! What `servoctl bench` reads during its window, and what it makes of it.
//!
//! - Telemetry (`<ns>/telemetry`, one record per daemon tick): compute time
//!   (`compute_ns`), whole-tick time (`tick_ns`), wake-up jitter
//!   (`wake_jitter_ns`), the period between consecutive ticks' wake-ups, the
//!   achieved rate, missed deadlines, stale-sample and fault ticks, and the
//!   telemetry records lost on the way (gaps in `tick`).
//! - Commands (`<ns>/joint_velocity`, as a second subscriber beside the
//!   plant): each echoes the joint sample it was computed from, so between
//!   two consecutive commands a `joint_seq` that repeats is a reused sample
//!   (the daemon ticked without a fresh one) and one that jumps by k > 1
//!   means k − 1 plant samples were never used (skipped).
//! - With `--attach` (no plant report): the plant's tick stamps
//!   (`<ns>/joint_state`), from which the end-to-end latency is
//!   reconstructed — the plant takes a command at its first tick after the
//!   command was published (≈ daemon wake-up + compute time), so latency =
//!   that tick − `joint_stamp_ns`.
//! - With `--compare-svd`: every 10th matching (joint, sensor) pair, up to
//!   `MAX_PAIRS`, as inputs for the offline timing.

use super::stats::histogram;
use anyhow::{anyhow, Context, Result};
use client::rpc::Session;
use hdrhistogram::Histogram;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use shm_types::{fault, JointState, JointVelocityCommand, SensorSample, Telemetry};
use std::collections::HashMap;

/// Largest number of recorded (joint, sensor) pairs for `--compare-svd`.
pub const MAX_PAIRS: usize = 500;
/// Keep one pair out of this many.
const PAIR_EVERY: u64 = 10;

/// A subscriber of a service that already exists (opened, never created).
pub struct Sub<T: core::fmt::Debug + ZeroCopySend + Copy + 'static> {
    _service: PortFactory<ipc::Service, T, ()>,
    subscriber: Subscriber<ipc::Service, T, ()>,
}

impl<T: core::fmt::Debug + ZeroCopySend + Copy + 'static> Sub<T> {
    pub fn open(session: &Session, name: &str) -> Result<Self> {
        let service_name = session.service_name(name)?;
        let service = match session
            .node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .open()
        {
            Ok(s) => s,
            Err(PublishSubscribeOpenError::DoesNotExist) => {
                return Err(anyhow!("{name} does not exist: is the rig running?"))
            }
            Err(e) => return Err(e).with_context(|| format!("cannot open {name}")),
        };
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow!("{e:?}"))
            .with_context(|| format!("cannot subscribe to {name}"))?;
        Ok(Self {
            _service: service,
            subscriber,
        })
    }

    /// The next buffered sample, if any.
    pub fn next(&self) -> Result<Option<T>> {
        Ok(self
            .subscriber
            .receive()
            .map_err(|e| anyhow!("{e:?}"))?
            .map(|s| *s))
    }
}

/// One tick as telemetry saw it: (tick index, wake-up stamp, deadline, missed so far).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct TickMark {
    tick: u64,
    stamp_ns: u64,
    deadline_ns: u64,
    missed: u64,
}

/// Accumulates everything read inside the window `[start_ns, end_ns)`.
pub struct Collector {
    pub start_ns: u64,
    pub end_ns: u64,
    pub compute: Histogram<u64>,
    pub tick: Histogram<u64>,
    pub wake_jitter: Histogram<u64>,
    pub period: Histogram<u64>,
    /// Ticks whose wake-up jitter was negative (woke before the deadline).
    pub early_wakes: u64,
    pub stale_ticks: u64,
    pub fault_ticks: u64,
    pub telemetry_received: u64,
    first: Option<TickMark>,
    last: Option<TickMark>,
    pub commands_observed: u64,
    /// Commands this reader missed (gaps in `seq`); the sample counts skip them.
    pub commands_missed: u64,
    pub samples_reused: u64,
    pub samples_skipped: u64,
    prev_command: Option<(u64, u64)>,
    /// `--attach`: plant tick stamps, commands (tick, wake, joint stamp), compute by tick.
    keep_streams: bool,
    plant_ticks: Vec<u64>,
    commands: Vec<(u64, u64, u64)>,
    compute_by_tick: HashMap<u64, u64>,
    /// `--compare-svd`: recorded inputs.
    keep_pairs: bool,
    pub pairs: Vec<(JointState, SensorSample)>,
    last_joint: Option<JointState>,
    /// servod's stages of the latency (sample → read → published), phase.
    pub stages: super::breakdown::DaemonStages,
}

impl Collector {
    pub fn new(start_ns: u64, end_ns: u64, keep_streams: bool, keep_pairs: bool) -> Self {
        Self {
            start_ns,
            end_ns,
            compute: histogram(),
            tick: histogram(),
            wake_jitter: histogram(),
            period: histogram(),
            early_wakes: 0,
            stale_ticks: 0,
            fault_ticks: 0,
            telemetry_received: 0,
            first: None,
            last: None,
            commands_observed: 0,
            commands_missed: 0,
            samples_reused: 0,
            samples_skipped: 0,
            prev_command: None,
            keep_streams,
            plant_ticks: Vec::new(),
            commands: Vec::new(),
            compute_by_tick: HashMap::new(),
            keep_pairs,
            pairs: Vec::new(),
            last_joint: None,
            stages: Default::default(),
        }
    }

    fn in_window(&self, stamp_ns: u64) -> bool {
        (self.start_ns..self.end_ns).contains(&stamp_ns)
    }

    pub fn on_telemetry(&mut self, t: &Telemetry) {
        if !self.in_window(t.stamp_ns) {
            return;
        }
        self.telemetry_received += 1;
        self.stages.on_telemetry(t);
        self.compute.saturating_record(t.compute_ns);
        self.tick.saturating_record(t.tick_ns);
        if t.wake_jitter_ns < 0 {
            self.early_wakes += 1;
        }
        self.wake_jitter
            .saturating_record(t.wake_jitter_ns.max(0) as u64);
        if t.fault & (fault::JOINT_STALE | fault::SENSOR_STALE) != 0 {
            self.stale_ticks += 1;
        }
        if t.fault != 0 {
            self.fault_ticks += 1;
        }
        let mark = TickMark {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            deadline_ns: (t.stamp_ns as i64 - t.wake_jitter_ns) as u64,
            missed: t.missed_deadlines,
        };
        if let Some(prev) = self.last {
            if mark.tick == prev.tick + 1 && mark.stamp_ns >= prev.stamp_ns {
                self.period.saturating_record(mark.stamp_ns - prev.stamp_ns);
            }
        }
        if self.first.is_none() {
            self.first = Some(mark);
        }
        if self.last.is_none_or(|l| mark.tick > l.tick) {
            self.last = Some(mark);
        }
        if self.keep_streams {
            self.compute_by_tick.insert(t.tick, t.compute_ns);
        }
    }

    pub fn on_command(&mut self, c: &JointVelocityCommand) {
        if !self.in_window(c.stamp_ns) {
            return;
        }
        self.commands_observed += 1;
        if let Some((seq, joint_seq)) = self.prev_command {
            if c.seq == seq + 1 {
                if c.joint_seq != 0 && joint_seq != 0 {
                    if c.joint_seq == joint_seq {
                        self.samples_reused += 1;
                    } else if c.joint_seq > joint_seq + 1 {
                        self.samples_skipped += c.joint_seq - joint_seq - 1;
                    }
                }
            } else if c.seq > seq {
                self.commands_missed += c.seq - seq - 1;
            }
        }
        self.prev_command = Some((c.seq, c.joint_seq));
        if self.keep_streams && c.joint_stamp_ns != 0 {
            self.commands.push((c.tick, c.stamp_ns, c.joint_stamp_ns));
        }
    }

    pub fn on_joint(&mut self, j: &JointState) {
        if self.keep_streams && self.start_ns <= j.stamp_ns {
            self.plant_ticks.push(j.stamp_ns);
        }
        if self.keep_pairs {
            self.last_joint = Some(*j);
        }
    }

    pub fn on_sensor(&mut self, s: &SensorSample) {
        if !self.keep_pairs || !self.in_window(s.stamp_ns) || self.pairs.len() >= MAX_PAIRS {
            return;
        }
        if let Some(j) = self.last_joint {
            if j.seq == s.joint_seq && s.joint_seq.is_multiple_of(PAIR_EVERY) {
                self.pairs.push((j, *s));
            }
        }
    }

    /// The achieved rate from the telemetry stamps of the first and last
    /// tick, and the drift of their deadlines from the `period_ns` grid.
    pub fn rate(&self, period_ns: u64) -> Rate {
        let (Some(a), Some(b)) = (self.first, self.last) else {
            return Rate::default();
        };
        let ticks = b.tick - a.tick;
        let span_ns = b.stamp_ns.saturating_sub(a.stamp_ns);
        let deadline_span_ns = b.deadline_ns as i64 - a.deadline_ns as i64;
        let period = period_ns.max(1) as i64;
        let grid_periods = (deadline_span_ns as f64 / period as f64).round() as i64;
        Rate {
            ticks: ticks + 1,
            span_s: span_ns as f64 * 1e-9,
            rate_hz: if span_ns == 0 {
                0.0
            } else {
                ticks as f64 * 1e9 / span_ns as f64
            },
            mean_period_ns: if ticks == 0 {
                0.0
            } else {
                span_ns as f64 / ticks as f64
            },
            deadline_drift_ns: deadline_span_ns - grid_periods * period,
            missed_deadlines: b.missed - a.missed,
            telemetry_lost: (ticks + 1).saturating_sub(self.telemetry_received),
        }
    }

    /// `--attach`: the end-to-end latency reconstructed from the streams.
    pub fn reconstructed_end_to_end(&mut self) -> Histogram<u64> {
        self.plant_ticks.sort_unstable();
        self.plant_ticks.dedup();
        reconstruct_end_to_end(&self.plant_ticks, &self.commands, &self.compute_by_tick)
    }
}

/// Rate and deadline figures of the window.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rate {
    /// Ticks from the first to the last one seen (inclusive).
    pub ticks: u64,
    pub span_s: f64,
    /// Ticks per second of wake-up time.
    pub rate_hz: f64,
    pub mean_period_ns: f64,
    /// Last deadline − first deadline − a whole number of periods: 0 when
    /// the absolute deadlines do not drift.
    pub deadline_drift_ns: i64,
    pub missed_deadlines: u64,
    /// Telemetry records of the window this reader never saw.
    pub telemetry_lost: u64,
}

/// For each command (tick, wake-up stamp, joint stamp): the plant's first
/// tick at or after the publication (wake-up + compute time of that tick)
/// minus the joint stamp. `plant_ticks` must be sorted.
pub fn reconstruct_end_to_end(
    plant_ticks: &[u64],
    commands: &[(u64, u64, u64)],
    compute_by_tick: &HashMap<u64, u64>,
) -> Histogram<u64> {
    let mut h = histogram();
    for &(tick, wake_ns, joint_stamp_ns) in commands {
        let published = wake_ns + compute_by_tick.get(&tick).copied().unwrap_or(0);
        let i = plant_ticks.partition_point(|&t| t < published);
        if let Some(&taken) = plant_ticks.get(i) {
            if taken >= joint_stamp_ns {
                h.saturating_record(taken - joint_stamp_ns);
            }
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn telemetry(tick: u64, stamp_ns: u64, jitter: i64, missed: u64, fault_bits: u32) -> Telemetry {
        Telemetry {
            tick,
            seq: tick,
            stamp_ns,
            wake_jitter_ns: jitter,
            missed_deadlines: missed,
            fault: fault_bits,
            compute_ns: 5_000,
            tick_ns: 9_000,
            ..Telemetry::default()
        }
    }

    fn command(seq: u64, joint_seq: u64, stamp_ns: u64) -> JointVelocityCommand {
        JointVelocityCommand {
            seq,
            tick: seq,
            joint_seq,
            stamp_ns,
            joint_stamp_ns: stamp_ns.saturating_sub(300_000),
            ..JointVelocityCommand::default()
        }
    }

    #[test]
    fn rate_period_and_lost_records_come_from_the_ticks_in_the_window() {
        let mut c = Collector::new(1_000_000_000, 2_000_000_000, false, false);
        c.on_telemetry(&telemetry(1, 999_000_000, 0, 0, 0));
        for k in 0..=100u64 {
            if k == 50 {
                continue;
            }
            let jitter = (k % 3) as i64 * 10_000;
            c.on_telemetry(&telemetry(
                10 + k,
                1_000_000_000 + k * 1_000_000 + jitter as u64,
                jitter,
                2,
                0,
            ));
        }
        let r = c.rate(1_000_000);
        assert_eq!(
            c.telemetry_received, 100,
            "the record before the window is ignored"
        );
        assert_eq!(r.ticks, 101, "ticks 10..=110");
        assert_eq!(r.telemetry_lost, 1, "tick 60 was never seen");
        assert_eq!(
            r.deadline_drift_ns, 0,
            "the deadlines stay on the 1 ms grid"
        );
        assert_eq!(
            c.rate(999_000).deadline_drift_ns,
            100_000,
            "on a 999 µs grid 100 periods drift by 100 µs"
        );
        assert!(
            (r.rate_hz - 1000.0).abs() < 0.5,
            "wake-ups at ≈ 1 kHz, got {}",
            r.rate_hz
        );
        assert_eq!(c.period.len(), 98, "periods only between consecutive ticks");
        assert_eq!(r.missed_deadlines, 0, "the counter did not move");
    }

    #[test]
    fn stale_faults_and_negative_jitter_are_counted() {
        let mut c = Collector::new(0, u64::MAX, false, false);
        c.on_telemetry(&telemetry(1, 10, -5, 0, fault::JOINT_STALE));
        c.on_telemetry(&telemetry(2, 20, 5, 0, fault::SOLVER));
        assert_eq!(c.stale_ticks, 1, "one stale tick");
        assert_eq!(c.fault_ticks, 2, "two faulty ticks");
        assert_eq!(c.early_wakes, 1, "one early wake-up");
        assert_eq!(c.wake_jitter.min(), 0, "negative jitter is recorded as 0");
    }

    #[test]
    fn repeated_and_jumping_joint_seqs_are_reused_and_skipped_samples() {
        let mut c = Collector::new(0, u64::MAX, false, false);
        c.on_command(&command(1, 10, 1_000_000));
        c.on_command(&command(2, 11, 2_000_000));
        c.on_command(&command(3, 11, 3_000_000));
        c.on_command(&command(4, 14, 4_000_000));
        c.on_command(&command(7, 30, 7_000_000));
        assert_eq!(c.commands_observed, 5, "five commands");
        assert_eq!(c.samples_reused, 1, "11 twice");
        assert_eq!(c.samples_skipped, 2, "12 and 13 never used");
        assert_eq!(
            c.commands_missed, 2,
            "commands 5 and 6 were missed and do not count as skipped samples"
        );
    }

    #[test]
    fn the_reconstructed_latency_is_the_next_plant_tick_after_publication() {
        let plant = [0, 1_000_000, 2_000_000, 3_000_000];
        let compute: HashMap<u64, u64> = [(1, 20_000), (2, 20_000)].into_iter().collect();
        // Sample of t = 0 used at wake 400 µs, published at 420 µs → taken at 1 ms.
        // Sample of t = 1 ms used at wake 990 µs, published 1.01 ms → taken at 2 ms.
        let h = reconstruct_end_to_end(
            &plant,
            &[(1, 400_000, 0), (2, 990_000, 1_000_000)],
            &compute,
        );
        assert_eq!(h.len(), 2, "both commands");
        for v in [h.min(), h.max()] {
            assert!(
                (v as f64 - 1e6).abs() < 1e3,
                "one period each, to 3 digits: {v}"
            );
        }
    }

    #[test]
    fn only_matching_pairs_every_tenth_are_kept_for_compare_svd() {
        let mut c = Collector::new(0, u64::MAX, false, true);
        for k in 1..=100u64 {
            let j = JointState {
                seq: k,
                stamp_ns: k,
                ..JointState::default()
            };
            c.on_joint(&j);
            let s = SensorSample {
                joint_seq: if k == 20 { 19 } else { k },
                stamp_ns: k,
                ..SensorSample::default()
            };
            c.on_sensor(&s);
        }
        assert_eq!(c.pairs.len(), 9, "10, 30, …, 100 (20 did not match)");
        assert!(
            c.pairs.iter().all(|(j, s)| j.seq == s.joint_seq),
            "each pair is one instant"
        );
    }
}
