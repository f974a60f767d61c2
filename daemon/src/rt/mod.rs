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
pub mod events;
pub mod locked;
pub mod options;
pub mod requests;
pub mod tick;
pub mod timing;

use crate::controller::Controller;
use crate::io::{publish, Ports};
use crate::record::Recorder;
use clock::now_ns;
use core::sync::atomic::{AtomicBool, Ordering};
use requests::RequestQueue;
use shm_types::ControlResponse;
use tick::{
    drain_joint, drain_sensor, publish_zero, record_tick, serve_requests, Latest, TickState,
};
use timing::{LockConfig, Timing};

pub use tick::{LoopConfig, SECOND_PLANT_HOLD_NS};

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
        let (published, ok) = locked::publish_command(ctl, ports, wake);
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

#[cfg(test)]
mod tests {
    use super::tick::Arrival;
    use super::*;
    use shm_types::{JointState, SensorSample};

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
