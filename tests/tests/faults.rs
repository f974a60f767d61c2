//! Faults through the real binaries, one namespace per test: what happens to
//! the inputs (dropouts, stale, NaN/inf, hidden points), to the peers
//! (SIGKILL and restart of viper-sim or servod, a second daemon), to the
//! operator's channel (misuse, garbage, vanishing clients) and to the
//! machine (CPU stress). Each test checks that the commanded velocity is
//! zero within 2 ticks of the fault becoming detectable, that status and
//! telemetry name the fault, and that servoing resumes when the cause goes
//! away. "Detected after N ticks" is measured on the daemon's command
//! stream (tick numbers and the sample stamps each command echoes) and
//! printed as a `fault-matrix` line (`cargo test -p tests --test faults --
//! --nocapture`).
//!
//! The real-time tests run one at a time (`one_at_a_time`): on a 2-core
//! machine two rigs side by side would mostly measure each other.

use serde_json::Value;
use shm_types::{
    fault, ControlRequest, FixedText, JointVelocityCommand, PlantFault, RequestCode, ResponseCode,
    FORMAT_VERSION,
};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tests::{
    detection, garbage_request, inject_fault, iox2_shm_files_of, max_abs, now_ns, temp_file,
    watch_commands, watch_joints, watch_sensor, watch_telemetry, CpuStress, RawControlClient, Rig,
    StreamWatcher,
};

/// The daemon's period and staleness threshold (servod defaults).
const PERIOD_NS: u64 = 1_000_000;
const MAX_AGE_NS: u64 = 20_000_000;
/// How long an injected fault lasts (long enough for status and watch).
const FAULT_S: f64 = 1.5;
/// Ticks allowed between a fault becoming detectable and a zero command.
const MAX_TICKS_LATE: u64 = 2;
/// Viper s850 speed limits as the plant saturates them (kinematics).
fn dq_max() -> [f64; 6] {
    use kinematics::Robot;
    kinematics::Viper850::default().dq_max()
}

static SERIAL: Mutex<()> = Mutex::new(());

/// Serializes the tests of this file (a failed test must not block the others).
fn one_at_a_time() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

type Commands = StreamWatcher<JointVelocityCommand>;

/// A real-time rig servoing with classic at λ = 0.5 (slow enough to still
/// be moving a few seconds in), with a watcher on its commands.
fn servoing_rig(label: &str, daemon_args: &[&str]) -> (Rig, Commands) {
    let mut rig = Rig::new(label);
    rig.start_plant(&[]);
    let cmds = watch_commands(&rig.ns);
    rig.start_daemon(&[&["--scheme", "classic"], daemon_args].concat());
    rig.wait_ready(Duration::from_secs(20));
    rig.servoctl_json(&["gain", "0.5"]);
    wait_moving(&cmds, now_ns(), "servoing before the fault");
    (rig, cmds)
}

fn healthy_and_moving(c: &JointVelocityCommand) -> bool {
    c.fault == 0 && max_abs(&c.dq) > 1e-6
}

/// Waits for 50 consecutive healthy moving commands received after `since_ns`.
fn wait_moving(cmds: &Commands, since_ns: u64, what: &str) -> JointVelocityCommand {
    let start = Instant::now();
    loop {
        let recent = cmds.since(since_ns);
        let run = recent
            .iter()
            .rev()
            .take_while(|c| healthy_and_moving(c))
            .count();
        if run >= 50 {
            return recent[recent.len() - run];
        }
        assert!(
            start.elapsed() < Duration::from_secs(15),
            "{what}: the daemon never servoed for 50 ticks in a row; last command {:?}",
            recent.last()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn names(v: &Value) -> Vec<String> {
    v["faults"]
        .as_array()
        .map(|a| a.iter().filter_map(|x| x.as_str().map(String::from)).collect())
        .unwrap_or_default()
}

/// `servoctl status --json` names `name` (polled for up to 1 s).
fn status_names(rig: &Rig, name: &str) -> Value {
    rig.wait_status(Duration::from_secs(1), &format!("{name} in status"), |s| {
        names(s).iter().any(|n| n == name)
    })
}

/// `servoctl watch --json --count 20`: every record names `name` and
/// carries a zero command.
fn telemetry_names(rig: &Rig, name: &str) {
    let records = rig.servoctl_watch_json(20);
    assert_eq!(records.len(), 20, "watch --count 20 prints 20 records");
    for r in &records {
        assert!(
            names(r).iter().any(|n| n == name),
            "telemetry record without {name}: {r}"
        );
        let dq: Vec<f64> = r["dq_rad_per_s"]
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_f64).collect())
            .unwrap_or_default();
        assert!(
            dq.len() == 6 && max_abs(&dq) == 0.0,
            "telemetry during {name} must show zero velocity, got {dq:?}"
        );
    }
}

/// Every command flagged with a fault must be exactly zero.
fn assert_zero_while_faulted(cmds: &[JointVelocityCommand]) {
    for c in cmds {
        assert!(
            c.fault == 0 || max_abs(&c.dq) == 0.0,
            "tick {}: fault {} but command {:?}",
            c.tick,
            fault::describe(c.fault),
            c.dq
        );
    }
}

/// One row of the fault matrix, printed for the issue.
fn matrix_row(fault: &str, ticks_late: u64, recovered: &str, test: &str) {
    println!("fault-matrix | {fault} | {ticks_late} | {recovered} | {test}");
}

/// When an injected fault becomes visible to the daemon.
enum Detectable {
    /// The sensor sample the daemon holds gets older than the limit.
    SensorAge,
    /// The joint sample the daemon holds gets older than the limit.
    JointAge,
    /// The first sensor sample (after the injection) that matches.
    SensorSample(fn(&shm_types::SensorSample) -> bool),
    /// The first joint sample (after the injection) that matches.
    JointSample(fn(&shm_types::JointState) -> bool),
}

/// Injects `fault` for `FAULT_S` into a servoing rig and checks detection,
/// naming, zero velocity and recovery.
fn injected_fault_case(
    label: &str,
    fault: PlantFault,
    bit: u32,
    name: &str,
    test: &str,
    detectable: Detectable,
) {
    let (rig, cmds) = servoing_rig(label, &[]);
    let sensor = matches!(detectable, Detectable::SensorSample(_)).then(|| watch_sensor(&rig.ns));
    let joints = matches!(detectable, Detectable::JointSample(_)).then(|| watch_joints(&rig.ns));
    std::thread::sleep(Duration::from_millis(50));
    let t_inject = now_ns();
    inject_fault(&rig.ns, fault, FAULT_S);
    let t_acked = now_ns();
    let first = cmds.wait_for(t_inject, Duration::from_secs(1), name, |c| {
        c.fault & bit != 0
    });
    assert_eq!(
        max_abs(&first.dq),
        0.0,
        "the first command flagged {name} must be zero"
    );
    let s = status_names(&rig, name);
    assert_eq!(s["scheme"], "classic", "the scheme is kept during {name}");
    telemetry_names(&rig, name);
    let fault_end = t_acked + (FAULT_S * 1e9) as u64;
    let back = cmds.wait_for(
        fault_end,
        Duration::from_secs_f64(FAULT_S + 5.0),
        "servoing again after the fault",
        healthy_and_moving,
    );
    rig.wait_status(Duration::from_secs(2), "status healthy again", |s| {
        s["fault_bits"] == 0
    });
    let all: Vec<JointVelocityCommand> = cmds.since(t_inject);
    assert_zero_while_faulted(&all);
    let first_bad_stamp = |stamps: Vec<u64>| -> u64 {
        *stamps
            .first()
            .unwrap_or_else(|| panic!("no faulty sample seen after the {fault:?} injection"))
    };
    let from = match detectable {
        Detectable::SensorAge => first.sensor_stamp_ns + MAX_AGE_NS,
        Detectable::JointAge => first.joint_stamp_ns + MAX_AGE_NS,
        Detectable::SensorSample(bad) => first_bad_stamp(
            sensor
                .as_ref()
                .expect("sensor watcher")
                .since(t_inject)
                .iter()
                .filter(|s| bad(s))
                .map(|s| s.stamp_ns)
                .collect(),
        ),
        Detectable::JointSample(bad) => first_bad_stamp(
            joints
                .as_ref()
                .expect("joint watcher")
                .since(t_inject)
                .iter()
                .filter(|j| bad(j))
                .map(|j| j.stamp_ns)
                .collect(),
        ),
    };
    let d = detection(&all, t_inject, bit, |_| from).expect("the flagged command is in the record");
    assert!(
        d.ticks_late <= MAX_TICKS_LATE,
        "{name}: {} unflagged ticks after the fault became detectable (≤ {MAX_TICKS_LATE})",
        d.ticks_late
    );
    let recovered_ms = back.stamp_ns.saturating_sub(fault_end) as f64 / 1e6;
    matrix_row(
        &format!("{fault:?}"),
        d.ticks_late,
        &format!(
            "yes, by itself, {recovered_ms:.0} ms after the cause ended ({} commands lost by the watcher)",
            cmds.gaps()
        ),
        test,
    );
}

#[test]
fn a_camera_dropout_stops_the_arm_within_2_ticks_of_staleness_and_servoing_resumes() {
    let _serial = one_at_a_time();
    injected_fault_case(
        "sensor-dropout",
        PlantFault::SensorDropout,
        fault::SENSOR_STALE,
        "sensor-stale",
        "a_camera_dropout_stops_the_arm_within_2_ticks_of_staleness_and_servoing_resumes",
        Detectable::SensorAge,
    );
}

#[test]
fn a_frozen_camera_stops_the_arm_within_2_ticks_of_staleness_and_servoing_resumes() {
    let _serial = one_at_a_time();
    injected_fault_case(
        "sensor-frozen",
        PlantFault::SensorFrozen,
        fault::SENSOR_STALE,
        "sensor-stale",
        "a_frozen_camera_stops_the_arm_within_2_ticks_of_staleness_and_servoing_resumes",
        Detectable::SensorAge,
    );
}

#[test]
fn a_joint_stream_dropout_stops_the_arm_within_2_ticks_of_staleness_and_servoing_resumes() {
    let _serial = one_at_a_time();
    injected_fault_case(
        "joint-dropout",
        PlantFault::JointDropout,
        fault::JOINT_STALE,
        "joint-stale",
        "a_joint_stream_dropout_stops_the_arm_within_2_ticks_of_staleness_and_servoing_resumes",
        Detectable::JointAge,
    );
}

#[test]
fn nan_image_points_stop_the_arm_within_2_ticks_and_servoing_resumes() {
    let _serial = one_at_a_time();
    injected_fault_case(
        "sensor-nan",
        PlantFault::SensorNan,
        fault::NON_FINITE,
        "non-finite-input",
        "nan_image_points_stop_the_arm_within_2_ticks_and_servoing_resumes",
        Detectable::SensorSample(|s| s.points().iter().any(|p| !p.x.is_finite())),
    );
}

#[test]
fn infinite_joint_positions_stop_the_arm_within_2_ticks_and_servoing_resumes() {
    let _serial = one_at_a_time();
    injected_fault_case(
        "joint-inf",
        PlantFault::JointInf,
        fault::NON_FINITE,
        "non-finite-input",
        "infinite_joint_positions_stop_the_arm_within_2_ticks_and_servoing_resumes",
        Detectable::JointSample(|j| j.q.iter().any(|q| q.is_infinite())),
    );
}

#[test]
fn too_few_visible_points_stop_the_arm_within_2_ticks_and_servoing_resumes() {
    let _serial = one_at_a_time();
    injected_fault_case(
        "points-hidden",
        PlantFault::PointsHidden,
        fault::NOT_ENOUGH_POINTS,
        "not-enough-points",
        "too_few_visible_points_stop_the_arm_within_2_ticks_and_servoing_resumes",
        Detectable::SensorSample(|s| s.visible_points() < s.points().len()),
    );
}
