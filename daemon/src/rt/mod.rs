//! The loop: periodic on absolute deadlines (real-time mode), or answering
//! each plant sample exactly once (lockstep mode). Its state is owned by the
//! one thread that runs it; requests are served between ticks. With a
//! `Recorder`, each tick and request is copied into its lock-free ring
//! (no allocation, no I/O: the writer thread does the file).

pub mod clock;
pub mod options;

use crate::controller::Controller;
use crate::io::{drain, publish, Ports};
use crate::record::Recorder;
use clock::{now_ns, WaitStrategy};
use core::sync::atomic::{AtomicBool, Ordering};
use shm_types::{ControlResponse, JointState, JointVelocityCommand, SensorSample};

/// How the loop runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoopConfig {
    pub period_ns: u64,
    pub wait: WaitStrategy,
    pub lockstep: bool,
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

/// The samples the loop keeps between ticks.
#[derive(Default)]
struct Latest {
    joint: Option<JointState>,
    sensor: Option<SensorSample>,
    answered_seq: Option<u64>,
}

/// What a tick needs besides the controller and the ports.
struct TickState<'r> {
    latest: Latest,
    resp: ControlResponse,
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
        failed_sends: 0,
        recorder,
    };
    ctl.start_ns = now_ns();
    if cfg.lockstep {
        run_lockstep(ctl, ports, stop, &mut st);
    } else {
        run_periodic(ctl, ports, cfg, stop, &mut st);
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
    let mut deadline = now_ns() + period;
    while !stop.load(Ordering::Relaxed) {
        let wake = cfg.wait.wait(deadline);
        drain(&ports.joint, &mut st.latest.joint);
        drain(&ports.sensor, &mut st.latest.sensor);
        let t0 = now_ns();
        ctl.step(wake, st.latest.joint.as_ref(), st.latest.sensor.as_ref());
        let compute = now_ns() - t0;
        st.failed_sends += !publish(&ports.command, &ctl.command) as u64;
        serve_requests(ctl, ports, st);
        let end = now_ns();
        let missed = end > deadline + period;
        ctl.record_timing(compute, end - wake, wake as i64 - deadline as i64, missed);
        record_tick(ctl, st, wake);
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
    while !stop.load(Ordering::Relaxed) {
        drain(&ports.joint, &mut st.latest.joint);
        drain(&ports.sensor, &mut st.latest.sensor);
        serve_requests(ctl, ports, st);
        let Some(seq) = matching_pair(&st.latest) else {
            std::thread::sleep(core::time::Duration::from_micros(20));
            continue;
        };
        let t0 = now_ns();
        ctl.step(t0, st.latest.joint.as_ref(), st.latest.sensor.as_ref());
        let compute = now_ns() - t0;
        st.failed_sends += !publish(&ports.command, &ctl.command) as u64;
        st.latest.answered_seq = Some(seq);
        ctl.record_timing(compute, now_ns() - t0, 0, false);
        record_tick(ctl, st, t0);
        st.failed_sends += !publish(&ports.telemetry, &ctl.telemetry) as u64;
    }
}

/// Hands the tick just computed at `now_ns` to the recorder (one copy into
/// its ring; a full ring drops the record and counts it).
fn record_tick(ctl: &Controller, st: &mut TickState, now_ns: u64) {
    if let Some(rec) = st.recorder.as_deref_mut() {
        rec.tick(
            now_ns,
            st.latest.joint.as_ref(),
            st.latest.sensor.as_ref(),
            ctl,
        );
    }
}

/// In lockstep, the seq of a joint/sensor pair taken at the same instant
/// that has not been answered yet.
fn matching_pair(latest: &Latest) -> Option<u64> {
    let (j, s) = (latest.joint.as_ref()?, latest.sensor.as_ref()?);
    let fresh = latest.answered_seq != Some(j.seq);
    (fresh && s.joint_seq == j.seq).then_some(j.seq)
}

/// Serves every pending request (non-blocking); each is recorded with the
/// tick it is applied before.
fn serve_requests(ctl: &mut Controller, ports: &Ports, st: &mut TickState) {
    while let Ok(Some(active)) = ports.server.receive() {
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
        dq: [0.0; 6],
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
