//! What every timing mode's tick shares: the loop's settings, the samples
//! held between ticks and who published them, the request queue, and the
//! steps around the law (recording, requests, the final zero command).
//! `mod.rs` runs the clock and lockstep modes, `locked.rs` the locked one.

use super::requests::{RequestQueue, REQUESTS_PER_TICK};
use super::timing::Timing;
use crate::controller::Controller;
use crate::io::{publish, Ports};
use crate::record::Recorder;
use realtime::clock::{now_ns, WaitStrategy};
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

/// The samples the loop keeps between ticks.
#[derive(Default)]
pub(super) struct Latest {
    pub(super) joint: Option<JointState>,
    pub(super) sensor: Option<SensorSample>,
    pub(super) answered_seq: Option<u64>,
    /// Lockstep: the newest joint seq received, and how and when it came.
    pub(super) arrival: Arrival,
    /// The publishers of the joint and camera samples.
    pub(super) joint_source: Source,
    pub(super) sensor_source: Source,
}

impl Latest {
    /// Hands the `second-plant` bit (either service, seen within
    /// [`SECOND_PLANT_HOLD_NS`] of `now_ns`) to the controller's next tick.
    pub(super) fn set_source_fault(&self, ctl: &mut Controller, now_ns: u64) {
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
pub(super) struct Source {
    /// Publisher id and wall time of the last sample.
    pub(super) last: Option<(u128, u64)>,
    /// When two publishers were last seen together.
    pub(super) conflict_ns: Option<u64>,
}

impl Source {
    pub(super) fn note(&mut self, publisher: u128, now_ns: u64, window_ns: u64) {
        if let Some((id, seen_ns)) = self.last {
            if id != publisher && now_ns.saturating_sub(seen_ns) <= window_ns {
                self.conflict_ns = Some(now_ns);
            }
        }
        self.last = Some((publisher, now_ns));
    }

    pub(super) fn conflict(&self, now_ns: u64) -> bool {
        self.conflict_ns
            .is_some_and(|t| now_ns.saturating_sub(t) <= SECOND_PLANT_HOLD_NS)
    }
}

/// Drains `sub` into `latest`, noting each sample's publisher. Returns how
/// many samples arrived; receive errors count as no sample.
pub(super) fn drain_noting<T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy>(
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
pub(super) fn drain_joint(ports: &Ports, latest: &mut Latest, now_ns: u64, window_ns: u64) -> u32 {
    drain_noting(
        &ports.joint,
        &mut latest.joint,
        &mut latest.joint_source,
        now_ns,
        window_ns,
    )
}

/// Drains the camera samples (see [`drain_noting`]).
pub(super) fn drain_sensor(ports: &Ports, latest: &mut Latest, now_ns: u64, window_ns: u64) -> u32 {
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
pub(super) struct Arrival {
    pub(super) seq: u64,
    /// Wall time the first copy was drained, ns.
    pub(super) first_ns: u64,
    pub(super) copies: u32,
}

impl Arrival {
    pub(super) fn note(&mut self, seq: u64, now_ns: u64) {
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

/// What a tick needs besides the controller and the ports.
pub(super) struct TickState<'r> {
    pub(super) latest: Latest,
    pub(super) resp: ControlResponse,
    pub(super) requests: RequestQueue,
    pub(super) failed_sends: u64,
    pub(super) recorder: Option<&'r mut Recorder>,
}

/// Hands the tick just computed at `now_ns` to the recorder (one copy into
/// its ring; a full ring drops the record and counts it). A failed writer
/// is named in status and this tick's telemetry (`recording-failed`); the
/// arm keeps servoing, the recording being a diagnostic.
pub(super) fn record_tick(ctl: &mut Controller, st: &mut TickState, now_ns: u64) {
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

/// Answers up to [`REQUESTS_PER_TICK`] requests, oldest first; the rest
/// stay parked for the next ticks (see [`requests`]). Each is recorded with
/// the tick it is applied before.
pub(super) fn serve_requests(ctl: &mut Controller, ports: &Ports, st: &mut TickState) {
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
pub(super) fn publish_zero(ctl: &Controller, ports: &Ports, latest: &Latest) {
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
