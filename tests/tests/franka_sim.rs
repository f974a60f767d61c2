//! servod drives a simulated FR3 through its own network interface:
//! franka-sim (PyPI 1.1.7, the robot's FCI protocol v10 over UDP, a MuJoCo
//! arm) with `--enforce-comm-constraints --enforce-motion-limits`,
//! `franka-plant` on franka-rs, `servod-virtual-camera` and servod, every one
//! a process of its own on a unique namespace and a free port.
//!
//! franka-sim is the referee: it aborts a motion (and logs why) on a lost
//! cycle run of 20, or on a commanded signal that breaks the FCI's position,
//! velocity, acceleration or jerk limits, as the robot does. Each test
//! parses its log. It is Python, and on this 2-core machine under load it
//! streams its state at ~750 Hz instead of 1 kHz: the tests judge what the
//! robot would judge (aborts, reflexes), and print the command success rate
//! and missed cycles the plant measured, without thresholds on speed.

use shm_types::{fault, plant_flag, JointState, PlantRequest, PlantRequestCode, PlantState};
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;
use tests::franka::{aborts_in, FrankaRig};
use tests::{max_abs, now_ns, plant_request, watch_commands, watch_joints, watch_telemetry};

/// One rig at a time: two franka-sims on 2 cores starve each other.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The final image error servoing must reach, px.
const CONVERGED_PX: f64 = 0.5;
/// Measured joint speed below which the arm is at rest, rad/s.
const AT_REST: f64 = 0.005;
/// Joint speed that shows the arm is being servoed, rad/s.
const MOVING: f64 = 0.01;

fn request(ns: &str, code: PlantRequestCode) {
    let r = plant_request(
        ns,
        PlantRequest {
            code: code.code(),
            ..Default::default()
        },
    );
    assert_eq!(
        r.code,
        0,
        "{code:?} refused: {}",
        r.message.as_str().unwrap_or("")
    );
}

fn start(label: &str) -> FrankaRig {
    FrankaRig::start(label, &["--enable"], &[], &["--scheme", "classic"])
}

fn state_of(j: &JointState) -> PlantState {
    PlantState::try_from(j.plant_state).expect("a valid plant state")
}

/// Waits until the arm moves (servod's command reached the joints).
fn wait_moving(joints: &tests::StreamWatcher<JointState>, since: u64) -> JointState {
    joints.wait_for(since, Duration::from_secs(30), "the arm moves", |j| {
        max_abs(&j.dq) > MOVING
    })
}

#[test]
fn servod_servoes_the_simulated_fr3_below_half_a_pixel_without_a_limit_violation() {
    let _serial = one_at_a_time();
    let mut r = start("fr-converge");
    let tele = watch_telemetry(&r.rig.ns);
    let t0 = now_ns();
    let first = tele.wait_for(t0, Duration::from_secs(30), "an image error", |t| {
        t.error_px.is_finite() && t.fault == 0
    });
    let done = tele.wait_for(t0, Duration::from_secs(120), "convergence", |t| {
        t.fault == 0 && t.error_px < CONVERGED_PX
    });
    let secs = (done.stamp_ns - first.stamp_ns) as f64 / 1e9;
    let (report, _) = r.stop_plant();
    let aborts = r.sim.aborts();
    eprintln!(
        "franka-sim: {:.1} px → {:.3} px in {secs:.1} s; plant {report}",
        first.error_px, done.error_px
    );
    assert!(
        first.error_px > 20.0,
        "the start is away from the goal: {} px",
        first.error_px
    );
    assert!(
        aborts.is_empty(),
        "franka-sim saw no violation: {aborts:#?}"
    );
    let stats = &report["stats"];
    assert!(
        stats["cycles"].as_u64().unwrap_or(0) > 1000,
        "the FCI loop ran: {report}"
    );
    assert_eq!(
        stats["motions"].as_u64(),
        Some(1),
        "one motion, never aborted: {report}"
    );
}

#[test]
fn killing_servod_ramps_the_arm_to_rest_on_the_plants_watchdog_without_a_reflex() {
    let _serial = one_at_a_time();
    let mut r = start("fr-kill-servod");
    let joints = watch_joints(&r.rig.ns);
    wait_moving(&joints, now_ns());
    let t_kill = now_ns();
    tests::Rig::kill(&mut r.rig.daemon);
    // The ramp lasts ~0.1 s of the robot's time; franka-sim may run at a
    // fraction of real time here, so give it seconds of wall time.
    std::thread::sleep(Duration::from_secs(4));
    let after = joints.since(t_kill);
    let rest = after
        .iter()
        .find(|j| j.plant_flags & plant_flag::WATCHDOG != 0 && max_abs(&j.dq) < AT_REST);
    let last = after.last().expect("joint samples after the kill");
    let ramp_s = rest.map(|j| (j.stamp_ns - t_kill) as f64 / 1e9);
    let aborts = r.sim.aborts();
    eprintln!(
        "franka-sim: servod killed → arm at rest after {ramp_s:?} s; last dq {:?}",
        last.dq
    );
    assert!(
        last.plant_flags & plant_flag::WATCHDOG != 0,
        "the plant's watchdog fired: flags {:#x}",
        last.plant_flags
    );
    assert!(
        aborts.is_empty(),
        "the ramp stayed within the limits: {aborts:#?}"
    );
    assert!(
        after
            .iter()
            .all(|j| state_of(j) == PlantState::VelocityControl
                && j.plant_flags & plant_flag::ROBOT_FAULT == 0),
        "the motion went on (no reflex, no abort) through the watchdog"
    );
    assert!(max_abs(&last.dq) < AT_REST, "at rest: {:?}", last.dq);
}

#[test]
fn killing_franka_plant_gives_servods_stale_fault_and_zero_velocity() {
    let _serial = one_at_a_time();
    let mut r = start("fr-kill-plant");
    let cmds = watch_commands(&r.rig.ns);
    tests::python::wait_servoing(&cmds, "servoing the FR3");
    let late = tests::python::kill_plant_and_check_zero(&mut r.rig, &cmds);
    eprintln!("fault-matrix | franka-plant SIGKILL | {late} ticks late");
}

#[test]
fn stop_e_stop_and_enable_work_and_stop_ramps_within_the_limits() {
    let _serial = one_at_a_time();
    let r = start("fr-stop");
    let ns = r.rig.ns.clone();
    let joints = watch_joints(&ns);
    let cmds = watch_commands(&ns);
    wait_moving(&joints, now_ns());

    let t = now_ns();
    request(&ns, PlantRequestCode::Stop);
    let stopped = joints.wait_for(t, Duration::from_secs(5), "stopped at rest", |j| {
        state_of(j) == PlantState::Stopped && max_abs(&j.dq) < AT_REST
    });
    cmds.wait_for(t, Duration::from_secs(2), "servod sees the stop", |c| {
        c.fault & fault::PLANT_NOT_READY != 0 && max_abs(&c.dq) == 0.0
    });
    let stop_s = (stopped.stamp_ns - t) as f64 / 1e9;
    let aborts = r.sim.aborts();
    assert!(
        aborts.is_empty(),
        "Stop ramps within the limits: {aborts:#?}"
    );

    let t = now_ns();
    request(&ns, PlantRequestCode::Enable);
    joints.wait_for(t, Duration::from_secs(5), "enabled", |j| {
        state_of(j) == PlantState::VelocityControl
    });
    cmds.wait_for(t, Duration::from_secs(10), "servoing resumes", |c| {
        c.fault == 0 && max_abs(&c.dq) > 0.0
    });
    wait_moving(&joints, t);

    let t = now_ns();
    request(&ns, PlantRequestCode::EmergencyStop);
    let estop = joints.wait_for(t, Duration::from_secs(5), "e-stopped at rest", |j| {
        state_of(j) == PlantState::EmergencyStop && max_abs(&j.dq) < AT_REST
    });
    let estop_s = (estop.stamp_ns - t) as f64 / 1e9;
    let t = now_ns();
    request(&ns, PlantRequestCode::Enable);
    joints.wait_for(t, Duration::from_secs(5), "enabled after the e-stop", |j| {
        state_of(j) == PlantState::VelocityControl
    });
    cmds.wait_for(
        t,
        Duration::from_secs(10),
        "servoing resumes after the e-stop",
        |c| c.fault == 0 && max_abs(&c.dq) > 0.0,
    );
    eprintln!("franka-sim: Stop → rest in {stop_s:.3} s; e-stop → rest in {estop_s:.3} s");
    let log = r.sim.log_text();
    let violations: Vec<_> = aborts_in(&log)
        .into_iter()
        .filter(|l| l.contains("motion limit violated"))
        .collect();
    assert!(
        violations.is_empty(),
        "no limit violation at any point: {violations:#?}"
    );
}

#[test]
fn a_provoked_communication_reflex_is_reported_and_recovered_on_enable() {
    let _serial = one_at_a_time();
    let mut r = start("fr-reflex");
    let ns = r.rig.ns.clone();
    let joints = watch_joints(&ns);
    let cmds = watch_commands(&ns);
    wait_moving(&joints, now_ns());
    // 400 ms without an answer: the robot aborts after 20 lost cycles
    // (franka-sim streams at 150–1000 Hz here, so 60–400 of them).
    let plant = r.rig.plant.as_ref().expect("franka-plant");
    plant.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(400));
    let t = now_ns();
    plant.signal(libc::SIGCONT);
    let faulted = joints.wait_for(t, Duration::from_secs(5), "the reflex reported", |j| {
        j.plant_flags & plant_flag::ROBOT_FAULT != 0 && state_of(j) == PlantState::Stopped
    });
    let log = r.sim.log_text();
    assert!(
        log.contains("consecutive lost command cycles")
            || log.contains("communication_constraints_violation"),
        "franka-sim aborted the motion for lost cycles:\n{log}"
    );
    cmds.wait_for(
        t,
        Duration::from_secs(2),
        "servod sees the stopped plant",
        |c| c.fault & fault::PLANT_NOT_READY != 0 && max_abs(&c.dq) == 0.0,
    );
    let t = now_ns();
    request(&ns, PlantRequestCode::Enable);
    joints.wait_for(t, Duration::from_secs(10), "recovered and enabled", |j| {
        state_of(j) == PlantState::VelocityControl && j.plant_flags & plant_flag::ROBOT_FAULT == 0
    });
    cmds.wait_for(
        t,
        Duration::from_secs(10),
        "servoing resumes after the reflex",
        |c| c.fault == 0 && max_abs(&c.dq) > 0.0,
    );
    wait_moving(&joints, t);
    let (report, _) = r.stop_plant();
    eprintln!(
        "franka-sim: reflex reported at seq {}; plant {report}",
        faulted.seq
    );
    assert_eq!(
        report["stats"]["recoveries"].as_u64(),
        Some(1),
        "one recovery: {report}"
    );
    assert_eq!(
        report["stats"]["motions"].as_u64(),
        Some(2),
        "a second motion: {report}"
    );
}
