//! The loop: periodic on absolute deadlines (real-time mode), or answering
//! each plant sample exactly once (lockstep mode). Its state is owned by the
//! one thread that runs it; requests are served between ticks.

pub mod clock;
pub mod options;

use crate::controller::Controller;
use crate::io::{drain, publish, Ports};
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
}

/// The samples the loop keeps between ticks.
#[derive(Default)]
struct Latest {
    joint: Option<JointState>,
    sensor: Option<SensorSample>,
    answered_seq: Option<u64>,
}

/// Runs until `stop` is set, then publishes zero velocity.
pub fn run(
    ctl: &mut Controller,
    ports: &Ports,
    cfg: &LoopConfig,
    stop: &AtomicBool,
) -> LoopSummary {
    let mut latest = Latest::default();
    let mut resp = ControlResponse::default();
    let mut failed_sends = 0;
    ctl.start_ns = now_ns();
    if cfg.lockstep {
        run_lockstep(ctl, ports, stop, &mut latest, &mut resp, &mut failed_sends);
    } else {
        run_periodic(
            ctl,
            ports,
            cfg,
            stop,
            &mut latest,
            &mut resp,
            &mut failed_sends,
        );
    }
    publish_zero(ctl, ports, &latest);
    LoopSummary {
        ticks: ctl.counters.ticks,
        missed_deadlines: ctl.counters.missed_deadlines,
        worst_compute_ns: ctl.counters.worst_compute_ns,
        failed_sends,
    }
}

fn run_periodic(
    ctl: &mut Controller,
    ports: &Ports,
    cfg: &LoopConfig,
    stop: &AtomicBool,
    latest: &mut Latest,
    resp: &mut ControlResponse,
    failed_sends: &mut u64,
) {
    let period = cfg.period_ns;
    let mut deadline = now_ns() + period;
    while !stop.load(Ordering::Relaxed) {
        let wake = cfg.wait.wait(deadline);
        drain(&ports.joint, &mut latest.joint);
        drain(&ports.sensor, &mut latest.sensor);
        let t0 = now_ns();
        ctl.step(wake, latest.joint.as_ref(), latest.sensor.as_ref());
        let compute = now_ns() - t0;
        *failed_sends += !publish(&ports.command, &ctl.command) as u64;
        serve_requests(ctl, ports, resp);
        let end = now_ns();
        let missed = end > deadline + period;
        ctl.record_timing(compute, end - wake, wake as i64 - deadline as i64, missed);
        *failed_sends += !publish(&ports.telemetry, &ctl.telemetry) as u64;
        deadline += period;
        // A tick that overran keeps the grid: skip the deadlines already past.
        while deadline + period <= now_ns() {
            deadline += period;
            ctl.counters.missed_deadlines += 1;
        }
    }
}

fn run_lockstep(
    ctl: &mut Controller,
    ports: &Ports,
    stop: &AtomicBool,
    latest: &mut Latest,
    resp: &mut ControlResponse,
    failed_sends: &mut u64,
) {
    while !stop.load(Ordering::Relaxed) {
        drain(&ports.joint, &mut latest.joint);
        drain(&ports.sensor, &mut latest.sensor);
        serve_requests(ctl, ports, resp);
        let Some(seq) = matching_pair(latest) else {
            std::thread::sleep(core::time::Duration::from_micros(20));
            continue;
        };
        let t0 = now_ns();
        ctl.step(t0, latest.joint.as_ref(), latest.sensor.as_ref());
        let compute = now_ns() - t0;
        *failed_sends += !publish(&ports.command, &ctl.command) as u64;
        latest.answered_seq = Some(seq);
        ctl.record_timing(compute, now_ns() - t0, 0, false);
        *failed_sends += !publish(&ports.telemetry, &ctl.telemetry) as u64;
    }
}

/// In lockstep, the seq of a joint/sensor pair taken at the same instant
/// that has not been answered yet.
fn matching_pair(latest: &Latest) -> Option<u64> {
    let (j, s) = (latest.joint.as_ref()?, latest.sensor.as_ref()?);
    let fresh = latest.answered_seq != Some(j.seq);
    (fresh && s.joint_seq == j.seq).then_some(j.seq)
}

/// Serves every pending request (non-blocking).
fn serve_requests(ctl: &mut Controller, ports: &Ports, resp: &mut ControlResponse) {
    while let Ok(Some(active)) = ports.server.receive() {
        ctl.handle(active.payload(), resp);
        let _ = active.send_copy(*resp);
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
