//! The loop: periodic on absolute deadlines (real-time mode), or answering
//! each plant sample exactly once (lockstep mode). Its state is owned by the
//! one thread that runs it; requests are served between ticks. With a
//! `Recorder`, each tick and request is copied into its lock-free ring
//! (no allocation, no I/O: the writer thread does the file).
//!
//! # Lockstep without a camera sample
//!
//! In lockstep a joint sample is normally answered together with the camera
//! sample of the same instant (`SensorSample::joint_seq == JointState::seq`).
//! When the camera drops out (no sample) or freezes (an old sample whose
//! `joint_seq` no longer advances), no such pair ever comes, and the plant
//! would wait for ever. So a joint sample is also answered, with the camera
//! sample the loop holds, which the controller flags `SENSOR_STALE` (zero
//! velocity), once both hold:
//!
//! - the *lockstep grace* has passed since its first copy arrived: the
//!   daemon's `max_sample_age_ns` (`--max-sample-age-ms`, 20 ms by
//!   default), measured in wall time while waiting;
//! - its copies prove that the plant finished publishing that instant: the
//!   lockstep plant republishes an unanswered sample (joint, then camera)
//!   every 5 ms, and [`REPUBLISHED_COPIES`] copies of one joint sample
//!   cannot all come from its first publication. A camera sample of that
//!   instant, had there been one, was then sent before the latest joint
//!   copy, and is drained after it in the same pass.
//!
//! A camera at its own rate (lockstep viper-sim with `--camera-rate-hz`)
//! states `frame_period_ns`: its frame, published with a joint sample when
//! one is due, is sent before that joint sample, so once the loop holds
//! such a sample every joint sample is answered at once with the newest
//! frame (the controller dates it by missed frames and pairs it with its
//! joint history).
//!
//! The matching pair is always looked for first, so a run with the camera
//! present never takes this branch, however slow the machine: it stays
//! bit-for-bit reproducible. Each camera-less tick costs about one grace of
//! wall time; simulated time advances one period per tick as usual, so a
//! camera fault timed in simulated time ends, and the first matching pair
//! resumes servoing (with the controller's ramp).

pub mod clock;
pub mod locked;
pub mod options;
pub mod requests;

use crate::controller::Controller;
use crate::io::{publish, Ports};
use crate::record::Recorder;
use clock::{now_ns, WaitStrategy};
use core::sync::atomic::{AtomicBool, Ordering};
use locked::{LockConfig, Timing};
use requests::{RequestQueue, REQUESTS_PER_TICK};
use shm_types::{ControlResponse, JointState, JointVelocityCommand, SensorSample};

/// How the loop runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoopConfig {
    pub period_ns: u64,
    pub wait: WaitStrategy,
    pub lockstep: bool,
    /// Real time: on own deadlines, or locked to the plant's samples.
    pub timing: Timing,
    /// Locked: fallback deadline this long after the next sample's expected instant, ns.
    pub lock_slack_ns: u64,
}

/// Totals printed when the loop ends.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoopSummary {
    pub ticks: u64,
    pub missed_deadlines: u64,
    pub worst_compute_ns: u64,
    pub failed_sends: u64,
    /// Records the recorder dropped because its ring was full.
    pub record_dropped: u64,
}

/// Lockstep: copies of one joint sample after which its first publication
/// is known to be complete. One `send` of the plant delivers at most two
/// copies to the daemon (the publisher's history of one sample, on the
/// first send after the daemon connected, then the sample itself), so a
/// third copy comes from a republication, which the plant starts only after
/// it sent the camera sample of the first.
pub const REPUBLISHED_COPIES: u32 = 3;

/// The samples the loop keeps between ticks.
#[derive(Default)]
struct Latest {
    joint: Option<JointState>,
    sensor: Option<SensorSample>,
    answered_seq: Option<u64>,
    /// Lockstep: the newest joint seq received, and how and when it came.
    arrival: Arrival,
    /// The publishers of the joint and camera samples.
    joint_source: Source,
    sensor_source: Source,
}

impl Latest {
    /// Hands the `second-plant` bit (either service, seen within
    /// [`SECOND_PLANT_HOLD_NS`] of `now_ns`) to the controller's next tick.
    fn set_source_fault(&self, ctl: &mut Controller, now_ns: u64) {
        let two = self.joint_source.conflict(now_ns) || self.sensor_source.conflict(now_ns);
        ctl.source_fault = if two {
            shm_types::fault::SECOND_PLANT
        } else {
            0
        };
    }
}

/// How long `second-plant` stays set after two publishers were last seen
/// (so that status, polled a few times a second, sees it), ns.
pub const SECOND_PLANT_HOLD_NS: u64 = 500_000_000;

/// Who publishes the samples of one service: iceoryx2 stamps each sample
/// with its publisher's unique id. Samples of two publishers within the
/// window (`max_sample_age`: both current) are two plants on the
/// namespace; a plant that restarted (its predecessor silent for longer) is
/// not.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Source {
    /// Publisher id and wall time of the last sample.
    last: Option<(u128, u64)>,
    /// When two publishers were last seen together.
    conflict_ns: Option<u64>,
}

impl Source {
    fn note(&mut self, publisher: u128, now_ns: u64, window_ns: u64) {
        if let Some((id, seen_ns)) = self.last {
            if id != publisher && now_ns.saturating_sub(seen_ns) <= window_ns {
                self.conflict_ns = Some(now_ns);
            }
        }
        self.last = Some((publisher, now_ns));
    }

    fn conflict(&self, now_ns: u64) -> bool {
        self.conflict_ns
            .is_some_and(|t| now_ns.saturating_sub(t) <= SECOND_PLANT_HOLD_NS)
    }
}

/// Drains `sub` into `latest`, noting each sample's publisher. Returns how
/// many samples arrived; receive errors count as no sample.
fn drain_noting<T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy>(
    sub: &iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, T, ()>,
    latest: &mut Option<T>,
    source: &mut Source,
    now_ns: u64,
    window_ns: u64,
) -> u32 {
    let mut n = 0;
    while let Ok(Some(sample)) = sub.receive() {
        source.note(sample.header().publisher_id().value(), now_ns, window_ns);
        *latest = Some(*sample.payload());
        n += 1;
    }
    n
}

/// Drains the joint samples (see [`drain_noting`]).
fn drain_joint(ports: &Ports, latest: &mut Latest, now_ns: u64, window_ns: u64) -> u32 {
    drain_noting(
        &ports.joint,
        &mut latest.joint,
        &mut latest.joint_source,
        now_ns,
        window_ns,
    )
}

/// Drains the camera samples (see [`drain_noting`]).
fn drain_sensor(ports: &Ports, latest: &mut Latest, now_ns: u64, window_ns: u64) -> u32 {
    drain_noting(
        &ports.sensor,
        &mut latest.sensor,
        &mut latest.sensor_source,
        now_ns,
        window_ns,
    )
}

/// Lockstep: copies received of the newest joint sample (by seq).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Arrival {
    seq: u64,
    /// Wall time the first copy was drained, ns.
    first_ns: u64,
    copies: u32,
}

impl Arrival {
    fn note(&mut self, seq: u64, now_ns: u64) {
        if self.copies > 0 && self.seq == seq {
            self.copies = self.copies.saturating_add(1);
        } else {
            *self = Self {
                seq,
                first_ns: now_ns,
                copies: 1,
            };
        }
    }
}

/// Why a lockstep tick runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Due {
    /// The joint and camera samples of one instant.
    Pair(u64),
    /// A joint sample with no camera sample of its instant within the grace.
    SensorMissing(u64),
}

impl Due {
    fn seq(self) -> u64 {
        match self {
            Self::Pair(s) | Self::SensorMissing(s) => s,
        }
    }
}

/// What a tick needs besides the controller and the ports.
struct TickState<'r> {
    latest: Latest,
    resp: ControlResponse,
    requests: RequestQueue,
    failed_sends: u64,
    recorder: Option<&'r mut Recorder>,
}

/// Runs until `stop` is set, then publishes zero velocity.
pub fn run(
    ctl: &mut Controller,
    ports: &Ports,
    cfg: &LoopConfig,
    stop: &AtomicBool,
) -> LoopSummary {
    run_recording(ctl, ports, cfg, stop, None)
}

/// [`run`], handing every tick and request to `recorder` when given.
pub fn run_recording(
    ctl: &mut Controller,
    ports: &Ports,
    cfg: &LoopConfig,
    stop: &AtomicBool,
    recorder: Option<&mut Recorder>,
) -> LoopSummary {
    let mut st = TickState {
        latest: Latest::default(),
        resp: ControlResponse::default(),
        requests: RequestQueue::new(),
        failed_sends: 0,
        recorder,
    };
    ctl.start_ns = now_ns();
    match (cfg.lockstep, cfg.timing) {
        (true, _) => {
            ctl.timing.mode = shm_types::timing_mode::LOCKSTEP;
            ctl.telemetry.timing_mode = shm_types::timing_mode::LOCKSTEP;
            run_lockstep(ctl, ports, stop, &mut st);
        }
        (false, Timing::Clock) => run_periodic(ctl, ports, cfg, stop, &mut st),
        (false, Timing::Locked(wait)) => {
            let lock = LockConfig {
                wait,
                slack_ns: cfg.lock_slack_ns,
            };
            locked::run_locked(ctl, ports, cfg, lock, stop, &mut st);
        }
    }
    publish_zero(ctl, ports, &st.latest);
    LoopSummary {
        ticks: ctl.counters.ticks,
        missed_deadlines: ctl.counters.missed_deadlines,
        worst_compute_ns: ctl.counters.worst_compute_ns,
        failed_sends: st.failed_sends,
        record_dropped: st.recorder.as_ref().map_or(0, |r| r.dropped()),
    }
}

fn run_periodic(
    ctl: &mut Controller,
    ports: &Ports,
    cfg: &LoopConfig,
    stop: &AtomicBool,
    st: &mut TickState,
) {
    let period = cfg.period_ns;
    let window = ctl.config.max_sample_age_ns;
    let mut deadline = now_ns() + period;
    while !stop.load(Ordering::Relaxed) {
        let wake = cfg.wait.wait(deadline);
        drain_joint(ports, &mut st.latest, wake, window);
        drain_sensor(ports, &mut st.latest, wake, window);
        st.latest.set_source_fault(ctl, wake);
        // The samples are dated against the time they were read: a sample
        // published after the wake-up is never "from the future".
        let t0 = now_ns();
        ctl.step(t0, st.latest.joint.as_ref(), st.latest.sensor.as_ref());
        let compute = now_ns() - t0;
        let (published, ok) = locked::publish_command(ctl, ports);
        st.failed_sends += !ok as u64;
        serve_requests(ctl, ports, st);
        let end = now_ns();
        let missed = end > deadline + period;
        ctl.record_timing(compute, end - wake, wake as i64 - deadline as i64, missed);
        ctl.timing.deadline_ticks += 1;
        let (mode, cause) = (
            shm_types::timing_mode::CLOCK,
            shm_types::tick_cause::DEADLINE,
        );
        locked::note_tick(ctl, st, mode, cause, wake, t0, published);
        record_tick(ctl, st, t0);
        st.failed_sends += !publish(&ports.telemetry, &ctl.telemetry) as u64;
        deadline += period;
        // A tick that overran keeps the grid: skip the deadlines already past.
        while deadline + period <= now_ns() {
            deadline += period;
            ctl.counters.missed_deadlines += 1;
        }
    }
}

fn run_lockstep(ctl: &mut Controller, ports: &Ports, stop: &AtomicBool, st: &mut TickState) {
    let grace_ns = ctl.config.max_sample_age_ns;
    while !stop.load(Ordering::Relaxed) {
        // Joints first: a camera sample sent before the joint copy just
        // drained is then in the sensor queue (see the module docs).
        drain_joints(ports, &mut st.latest, grace_ns);
        drain_sensor(ports, &mut st.latest, now_ns(), grace_ns);
        serve_requests(ctl, ports, st);
        let Some(due) = lockstep_due(&st.latest, grace_ns, now_ns()) else {
            std::thread::sleep(core::time::Duration::from_micros(20));
            continue;
        };
        let t0 = now_ns();
        st.latest.set_source_fault(ctl, t0);
        // Without a pair the held camera sample is of another instant (or
        // absent), so the controller flags it SENSOR_STALE: zero velocity.
        ctl.step(t0, st.latest.joint.as_ref(), st.latest.sensor.as_ref());
        let compute = now_ns().saturating_sub(t0);
        st.failed_sends += !publish(&ports.command, &ctl.command) as u64;
        st.latest.answered_seq = Some(due.seq());
        ctl.record_timing(compute, now_ns().saturating_sub(t0), 0, false);
        record_tick(ctl, st, t0);
        st.failed_sends += !publish(&ports.telemetry, &ctl.telemetry) as u64;
    }
}

/// Lockstep: drains the joint samples, keeping the newest and counting the
/// copies of its seq. Receive errors count as no sample.
fn drain_joints(ports: &Ports, latest: &mut Latest, window_ns: u64) {
    let now = now_ns();
    while let Ok(Some(sample)) = ports.joint.receive() {
        let id = sample.header().publisher_id().value();
        latest.joint_source.note(id, now, window_ns);
        let j = *sample.payload();
        latest.arrival.note(j.seq, now);
        latest.joint = Some(j);
    }
}

/// Hands the tick just computed at `now_ns` to the recorder (one copy into
/// its ring; a full ring drops the record and counts it). A failed writer
/// is named in status and this tick's telemetry (`recording-failed`); the
/// arm keeps servoing, the recording being a diagnostic.
fn record_tick(ctl: &mut Controller, st: &mut TickState, now_ns: u64) {
    if let Some(rec) = st.recorder.as_deref_mut() {
        rec.tick(
            now_ns,
            st.latest.joint.as_ref(),
            st.latest.sensor.as_ref(),
            ctl,
        );
        if rec.failed() {
            ctl.external_fault |= shm_types::fault::RECORDING_FAILED;
            ctl.telemetry.fault |= shm_types::fault::RECORDING_FAILED;
        }
    }
}

/// In lockstep, whether the newest joint sample is to be answered now: with
/// the camera sample of its instant if the loop holds it, else once the
/// grace has passed and a republication showed the plant sent no camera
/// sample of that instant (see the module docs). `None` once answered.
fn lockstep_due(latest: &Latest, grace_ns: u64, now_ns: u64) -> Option<Due> {
    let j = latest.joint.as_ref()?;
    if latest.answered_seq == Some(j.seq) {
        return None;
    }
    // A camera at its own rate (`frame_period_ns` > 0) publishes its frame,
    // when there is one, before the joint sample of that instant: it is
    // drained after it, so the held frame is the newest one.
    if latest
        .sensor
        .as_ref()
        .is_some_and(|s| s.joint_seq == j.seq || s.frame_period_ns > 0)
    {
        return Some(Due::Pair(j.seq));
    }
    let a = &latest.arrival;
    let given_up = a.seq == j.seq
        && a.copies >= REPUBLISHED_COPIES
        && now_ns.saturating_sub(a.first_ns) >= grace_ns;
    given_up.then_some(Due::SensorMissing(j.seq))
}

/// Answers up to [`REQUESTS_PER_TICK`] requests, oldest first; the rest
/// stay parked for the next ticks (see [`requests`]). Each is recorded with
/// the tick it is applied before.
fn serve_requests(ctl: &mut Controller, ports: &Ports, st: &mut TickState) {
    st.requests.take(&ports.server);
    for _ in 0..REQUESTS_PER_TICK {
        let Some(active) = st.requests.pop_oldest() else {
            break;
        };
        let applied_tick = ctl.tick_index();
        ctl.handle(active.payload(), &mut st.resp);
        if let Some(rec) = st.recorder.as_deref_mut() {
            rec.request(applied_tick, now_ns(), active.payload());
        }
        let _ = active.send_copy(st.resp);
    }
}

/// Zero velocity, published a few times so a plant that drops one sample
/// still sees it, before the daemon exits.
fn publish_zero(ctl: &Controller, ports: &Ports, latest: &Latest) {
    let mut cmd = JointVelocityCommand {
        dq: [0.0; shm_types::MAX_JOINTS],
        ..ctl.command
    };
    cmd.seq = ctl.command.seq + 1;
    if let Some(j) = &latest.joint {
        cmd.joint_seq = j.seq;
        cmd.joint_stamp_ns = j.stamp_ns;
    }
    for _ in 0..3 {
        cmd.stamp_ns = now_ns();
        publish(&ports.command, &cmd);
        std::thread::sleep(core::time::Duration::from_micros(500));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GRACE: u64 = 20_000_000;
    const T0: u64 = 1_000_000_000;

    /// Joint sample `seq` received `copies` times from `T0` on, and the
    /// camera sample taken with joint sample `sensor_of` (if any).
    fn latest(seq: u64, copies: u32, sensor_of: Option<u64>) -> Latest {
        let mut l = Latest {
            joint: Some(JointState {
                seq,
                ..JointState::default()
            }),
            sensor: sensor_of.map(|k| SensorSample {
                seq: k,
                joint_seq: k,
                ..SensorSample::default()
            }),
            ..Latest::default()
        };
        for i in 0..copies {
            l.arrival.note(seq, T0 + u64::from(i) * 5_000_000);
        }
        l
    }

    #[test]
    fn the_camera_sample_of_the_same_instant_is_answered_at_once_and_preferred() {
        assert_eq!(
            lockstep_due(&latest(7, 1, Some(7)), GRACE, T0),
            Some(Due::Pair(7)),
            "a pair is answered without waiting"
        );
        assert_eq!(
            lockstep_due(&latest(7, 9, Some(7)), GRACE, T0 + 10 * GRACE),
            Some(Due::Pair(7)),
            "a pair is a pair however long it took"
        );
        let mut answered = latest(7, 9, Some(7));
        answered.answered_seq = Some(7);
        assert_eq!(
            lockstep_due(&answered, GRACE, T0 + 10 * GRACE),
            None,
            "each joint sample is answered once"
        );
    }

    #[test]
    fn without_a_camera_sample_the_joint_sample_is_answered_after_the_grace_and_a_republication() {
        for sensor_of in [None, Some(6), Some(3)] {
            let what = format!("camera sample of {sensor_of:?} for joint sample 7");
            assert_eq!(
                lockstep_due(&latest(7, 5, sensor_of), GRACE, T0 + GRACE - 1),
                None,
                "{what}: not within the grace"
            );
            assert_eq!(
                lockstep_due(&latest(7, 2, sensor_of), GRACE, T0 + 10 * GRACE),
                None,
                "{what}: two copies may both come from the first publication"
            );
            assert_eq!(
                lockstep_due(&latest(7, 3, sensor_of), GRACE, T0 + GRACE),
                Some(Due::SensorMissing(7)),
                "{what}: answered (stale) after the grace and a republication"
            );
        }
    }

    #[test]
    fn the_copies_are_counted_per_joint_sample() {
        let mut a = Arrival::default();
        a.note(4, T0);
        a.note(4, T0 + 5);
        a.note(5, T0 + 9);
        assert_eq!(
            a,
            Arrival {
                seq: 5,
                first_ns: T0 + 9,
                copies: 1
            },
            "a new seq starts a new count and a new grace"
        );
        let mut l = latest(8, 3, None);
        l.joint = Some(JointState {
            seq: 9,
            ..JointState::default()
        });
        assert_eq!(
            lockstep_due(&l, GRACE, T0 + 10 * GRACE),
            None,
            "copies of another joint sample prove nothing"
        );
    }
}
