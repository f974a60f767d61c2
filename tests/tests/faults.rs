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
    detection, garbage_request, inject_fault, inject_fault_answered, iox2_shm_files_of, max_abs,
    now_ns, temp_file, watch_commands, watch_joints, watch_sensor, watch_telemetry, CpuStress,
    RawControlClient, Rig, StreamWatcher,
};

/// The daemon's period and staleness threshold (servod defaults).
const PERIOD_NS: u64 = 1_000_000;
const MAX_AGE_NS: u64 = 20_000_000;
/// How long an injected fault lasts (long enough for status and watch).
const FAULT_S: f64 = 1.5;
/// Ticks allowed between a fault becoming detectable and a zero command.
const MAX_TICKS_LATE: u64 = 2;
/// Viper s850 speed limits as the plant saturates them (kinematics).
fn dq_max() -> [f64; kinematics::MAX_DOF] {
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
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_str().map(String::from))
                .collect()
        })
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
            dq.len() == shm_types::MAX_JOINTS && max_abs(&dq) == 0.0,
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
    let last = all
        .iter()
        .rev()
        .find(|c| c.fault & bit != 0)
        .expect("flagged commands");
    assert!(
        back.tick > last.tick,
        "servoing resumed after the last flagged tick"
    );
    matrix_row(
        &format!("{fault:?} → {name}"),
        d.ticks_late,
        &format!(
            "yes, by itself: moving {:.1} ms after the last flagged tick (flagged {:.1} ms after the \
             injection request, for {:.0} ms; watcher lost {} commands)",
            (back.stamp_ns - last.stamp_ns) as f64 / 1e6,
            first.stamp_ns.saturating_sub(t_inject) as f64 / 1e6,
            (last.stamp_ns - first.stamp_ns) as f64 / 1e6,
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

// ------------------------------------------------------------------ peers

#[test]
fn a_killed_viper_sim_zeroes_the_commands_within_2_ticks_and_servoing_resumes_when_it_restarts() {
    let _serial = one_at_a_time();
    let (mut rig, cmds) = servoing_rig("plant-kill", &[]);
    let both = fault::JOINT_STALE | fault::SENSOR_STALE;
    let t_kill = now_ns();
    let old_pid = Rig::kill(&mut rig.plant);
    let first = cmds.wait_for(t_kill, Duration::from_secs(1), "stale inputs", |c| {
        c.fault & both == both
    });
    assert_eq!(
        max_abs(&first.dq),
        0.0,
        "zero command once the plant is gone"
    );
    status_names(&rig, "joint-stale");
    let s = status_names(&rig, "sensor-stale");
    let ticks_without_plant = s["ticks"].as_u64().unwrap_or(0);
    telemetry_names(&rig, "joint-stale");
    telemetry_names(&rig, "sensor-stale");
    let t_restart = now_ns();
    rig.start_plant(&[]);
    let back = cmds.wait_for(
        t_restart,
        Duration::from_secs(10),
        "servoing with the restarted plant",
        healthy_and_moving,
    );
    let healthy = rig.wait_status(Duration::from_secs(2), "healthy again", |s| {
        s["fault_bits"] == 0
    });
    assert!(
        healthy["ticks"].as_u64().unwrap_or(0) > ticks_without_plant,
        "the loop kept ticking without a plant"
    );
    assert!(
        !tests::dead_node_pids().contains(&old_pid),
        "the restarted plant removed the dead plant's iceoryx2 resources"
    );
    let all = cmds.since(t_kill);
    assert_zero_while_faulted(&all);
    let d = detection(&all, t_kill, both, |c| {
        c.joint_stamp_ns.min(c.sensor_stamp_ns) + MAX_AGE_NS
    })
    .expect("flagged command recorded");
    assert!(
        d.ticks_late <= MAX_TICKS_LATE,
        "{} unflagged ticks after the plant's samples went stale",
        d.ticks_late
    );
    matrix_row(
        "viper-sim SIGKILL → joint-stale,sensor-stale",
        d.ticks_late,
        &format!(
            "yes, by itself when viper-sim restarts: moving {:.0} ms after the restart",
            back.stamp_ns.saturating_sub(t_restart) as f64 / 1e6
        ),
        "a_killed_viper_sim_zeroes_the_commands_within_2_ticks_and_servoing_resumes_when_it_restarts",
    );
}

#[test]
fn a_killed_servod_is_stopped_by_the_plant_watchdog_and_a_restarted_one_cleans_up_and_servoes_on_request(
) {
    let _serial = one_at_a_time();
    let (mut rig, cmds) = servoing_rig("servod-kill", &[]);
    let joints = watch_joints(&rig.ns);
    // Three rounds: without dead-node cleanup the third daemon would find
    // the publisher slots of `joint_velocity` (2) taken by dead ones.
    let mut worst_stop_ms: f64 = 0.0;
    for round in 1..=3 {
        joints.wait_for(now_ns(), Duration::from_secs(10), "the arm moving", |j| {
            max_abs(&j.dq) > 1e-6
        });
        let t_kill = now_ns();
        let pid = Rig::kill(&mut rig.daemon);
        assert!(
            tests::dead_node_pids().contains(&pid),
            "round {round}: the killed servod's node is dead and its resources stale"
        );
        let stopped = joints.wait_for(
            t_kill,
            Duration::from_secs(1),
            "the plant's watchdog stopping the arm",
            |j| max_abs(&j.dq) == 0.0 && j.plant_flags & shm_types::plant_flag::WATCHDOG != 0,
        );
        let stop_ms = stopped.stamp_ns.saturating_sub(t_kill) as f64 / 1e6;
        worst_stop_ms = worst_stop_ms.max(stop_ms);
        assert!(
            stop_ms <= 20.0,
            "round {round}: the watchdog stopped the arm {stop_ms:.1} ms after SIGKILL"
        );
        // Restarted without --scheme: it holds (zero velocity) until asked.
        let t_restart = now_ns();
        rig.start_daemon(&[]);
        let s = rig.wait_ready(Duration::from_secs(20));
        assert_ne!(
            s["pid"].as_i64(),
            Some(i64::from(pid)),
            "a new daemon answers"
        );
        assert_eq!(s["scheme"], "hold", "the restarted daemon holds");
        assert!(
            !tests::dead_node_pids().contains(&pid),
            "round {round}: the restarted servod removed the dead one's shared memory"
        );
        std::thread::sleep(Duration::from_millis(300));
        let still: Vec<_> = joints.since(t_restart);
        assert!(!still.is_empty(), "joint samples after the restart");
        assert!(
            still.iter().all(|j| max_abs(&j.dq) == 0.0),
            "round {round}: the arm moved before servoing was requested"
        );
        let t_request = now_ns();
        let ack = rig.servoctl_json(&["switch", "classic"]);
        assert_eq!(ack["ok"], true, "switch acknowledged: {ack}");
        rig.servoctl_json(&["gain", "0.5"]);
        wait_moving(&cmds, t_request, "servoing after the switch request");
    }
    matrix_row(
        "servod SIGKILL → plant watchdog",
        0,
        &format!(
            "yes, on request (`servoctl switch classic`) after restart; watchdog stop ≤ {worst_stop_ms:.1} ms, \
             dead node cleaned by the restart, 3 rounds"
        ),
        "a_killed_servod_is_stopped_by_the_plant_watchdog_and_a_restarted_one_cleans_up_and_servoes_on_request",
    );
}

#[test]
fn a_second_servod_on_the_same_namespace_refuses_to_start_with_a_clear_message() {
    let _serial = one_at_a_time();
    let mut rig = Rig::new("two-daemons");
    rig.start_plant(&[]);
    rig.start_daemon(&["--scheme", "classic"]);
    let before = rig.wait_ready(Duration::from_secs(20));
    let first_pid = before["pid"].as_u64().expect("pid");
    let mut second = rig.spawn_daemon(&["--scheme", "classic"]);
    let status = second
        .wait_exit(Duration::from_secs(10))
        .expect("the second servod must exit");
    let err = second.stderr();
    assert_eq!(status.code(), Some(1), "exit code 1; stderr: {err}");
    assert!(
        err.contains("another servod already runs on namespace")
            && err.contains(&rig.ns)
            && err.contains(&first_pid.to_string()),
        "the message names the namespace and the running daemon's pid: {err}"
    );
    std::thread::sleep(Duration::from_millis(100));
    let after = rig.servoctl_json(&["status"]);
    assert_eq!(
        after["pid"].as_u64(),
        Some(first_pid),
        "the first one still answers"
    );
    assert!(
        after["ticks"].as_u64() > before["ticks"].as_u64(),
        "the first one keeps ticking"
    );
    matrix_row(
        "second servod on the namespace",
        0,
        "n/a: refused at start-up (exit 1, names the namespace and pid); the first keeps running",
        "a_second_servod_on_the_same_namespace_refuses_to_start_with_a_clear_message",
    );
}

// ------------------------------------------------------------------ clients

fn request(code: RequestCode) -> ControlRequest {
    ControlRequest::new(code)
}

fn named(code: RequestCode, name: &str) -> ControlRequest {
    ControlRequest {
        name: FixedText::new(name),
        ..request(code)
    }
}

fn valued(code: RequestCode, name: &str, value: f64) -> ControlRequest {
    ControlRequest {
        value,
        ..named(code, name)
    }
}

/// Small xorshift for garbage bytes.
fn noise(seed: u64, n: usize) -> Vec<u8> {
    let mut x = seed | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect()
}

/// Every kind of misuse of the control channel, the raw requests `rounds`
/// times over; asserts each answer. Returns how many requests were made.
fn misuse(rig: &Rig, rounds: usize) -> usize {
    let client = RawControlClient::open(&rig.ns);
    let timeout = Duration::from_secs(2);
    let mut cases: Vec<(&str, ControlRequest, ResponseCode)> = vec![
        (
            "code 999",
            ControlRequest {
                code: 999,
                ..request(RequestCode::Status)
            },
            ResponseCode::Malformed,
        ),
        (
            "format_version 7",
            ControlRequest {
                format_version: 7,
                ..request(RequestCode::Status)
            },
            ResponseCode::Malformed,
        ),
        (
            "name.len 1000",
            ControlRequest {
                name: FixedText {
                    len: 1000,
                    bytes: [b'x'; 48],
                },
                ..request(RequestCode::Switch)
            },
            ResponseCode::Malformed,
        ),
        (
            "invalid UTF-8 name",
            ControlRequest {
                name: FixedText {
                    len: 4,
                    bytes: [0xff; 48],
                },
                ..request(RequestCode::Switch)
            },
            ResponseCode::Malformed,
        ),
        (
            "choice.len 1000 with a valid value",
            ControlRequest {
                choice: FixedText {
                    len: 1000,
                    bytes: [b'y'; 32],
                },
                ..valued(RequestCode::SetParam, "classic.lambda", 0.7)
            },
            ResponseCode::Malformed,
        ),
        (
            "unknown scheme",
            named(RequestCode::Switch, "warp-drive"),
            ResponseCode::UnknownScheme,
        ),
        (
            "unknown parameter",
            valued(RequestCode::SetParam, "classic.zeta", 1.0),
            ResponseCode::UnknownParameter,
        ),
        (
            "parameter without scheme",
            valued(RequestCode::SetParam, "lambda", 1.0),
            ResponseCode::UnknownParameter,
        ),
        (
            "parameter of an unknown scheme",
            valued(RequestCode::SetParam, "nosuch.lambda", 1.0),
            ResponseCode::UnknownScheme,
        ),
        (
            "negative gain",
            valued(RequestCode::SetGain, "", -1.0),
            ResponseCode::OutOfRange,
        ),
        (
            "huge gain",
            valued(RequestCode::SetGain, "", 1e9),
            ResponseCode::OutOfRange,
        ),
        (
            "NaN gain",
            valued(RequestCode::SetGain, "", f64::NAN),
            ResponseCode::NotFinite,
        ),
        (
            "infinite gain",
            valued(RequestCode::SetGain, "", f64::INFINITY),
            ResponseCode::NotFinite,
        ),
        (
            "NaN parameter",
            valued(RequestCode::SetParam, "classic.lambda", f64::NAN),
            ResponseCode::NotFinite,
        ),
        (
            "unknown choice",
            ControlRequest {
                choice: FixedText::new("bogus"),
                ..named(RequestCode::SetParam, "classic.interaction")
            },
            ResponseCode::UnknownParameter,
        ),
        (
            "NaN target",
            ControlRequest {
                values: [0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0],
                ..request(RequestCode::SetTarget)
            },
            ResponseCode::Malformed,
        ),
        (
            "target behind the camera",
            ControlRequest {
                values: [0.0, 0.0, -0.5, 0.0, 0.0, 0.0],
                ..request(RequestCode::SetTarget)
            },
            ResponseCode::OutOfRange,
        ),
        (
            "parameter index beyond the table",
            ControlRequest {
                index: 9999,
                ..request(RequestCode::GetParam)
            },
            ResponseCode::UnknownParameter,
        ),
    ];
    for pattern in [vec![0x00], vec![0xff], vec![0xa5, 0x5a]] {
        cases.push((
            "garbage bytes",
            garbage_request(&pattern),
            ResponseCode::Malformed,
        ));
    }
    for seed in 1..=5u64 {
        let size = core::mem::size_of::<ControlRequest>();
        cases.push((
            "random bytes",
            garbage_request(&noise(seed, size)),
            ResponseCode::Malformed,
        ));
        // Random bytes behind a valid header: the text fields are garbage.
        let mut r = garbage_request(&noise(seed + 100, size));
        r.format_version = FORMAT_VERSION;
        r.code = RequestCode::SetParam.code();
        r.name.len = 48 + (r.name.len % 1000);
        cases.push(("random bytes, valid header", r, ResponseCode::Malformed));
    }
    let count = cases.len() * rounds;
    for (what, req, expected) in cases.iter().cycle().take(count) {
        let resp = client
            .call(*req, timeout)
            .unwrap_or_else(|| panic!("{what}: no response (the daemon must answer)"));
        assert_eq!(
            resp.code,
            expected.code(),
            "{what}: expected {expected:?}, got code {} ({})",
            resp.code,
            resp.message
        );
        assert!(
            !resp.message.to_string().is_empty(),
            "{what}: the error says what was wrong"
        );
    }
    // A client that sends and disappears without reading its responses.
    for _ in 0..20 {
        client.send_and_forget(request(RequestCode::Status));
    }
    drop(client);
    // The command line refuses with exit code 2 and a message.
    for args in [
        &["switch", "warp-drive"][..],
        &["gain", "-1"][..],
        &["set", "classic.zeta", "1"][..],
    ] {
        let out = rig.servoctl(args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "servoctl {args:?}: refused with exit code 2; stderr {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!out.stderr.is_empty(), "servoctl {args:?} says why");
    }
    // Clients killed mid-request, more than the service has client slots:
    // their dead nodes are cleaned up by the next client.
    for k in 0..(shm_types::services::qos::MAX_CLIENTS + 4) {
        let mut p = std::process::Command::new(tests::bin("servoctl"))
            .args(["--namespace", rig.ns.as_str(), "status"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("start servoctl");
        std::thread::sleep(Duration::from_millis((k % 8) as u64 * 3));
        let _ = p.kill();
        let _ = p.wait();
    }
    count + 20 + 3 + shm_types::services::qos::MAX_CLIENTS + 4
}

/// The status after misuse: nothing changed.
fn assert_unchanged(rig: &Rig, lambda: f64) -> Value {
    let s = rig.servoctl_json(&["status"]);
    assert_eq!(s["scheme"], "classic", "misuse switched nothing: {s}");
    assert_eq!(
        s["lambda_per_s"].as_f64(),
        Some(lambda),
        "misuse changed no gain: {s}"
    );
    s
}

#[test]
fn client_misuse_gets_errors_and_leaves_the_lockstep_commands_bit_for_bit_unchanged() {
    let _serial = one_at_a_time();
    let cfg = temp_file(
        "misuse-lockstep.toml",
        "scheme = \"classic\"\n[schemes.classic]\nlambda = 1.0\n",
    );
    let cfg = cfg.to_str().expect("utf-8 path");
    let start = |label: &str| {
        let mut rig = Rig::new(label);
        rig.start_plant(&["--lockstep"]);
        let cmds = watch_commands(&rig.ns);
        rig.start_daemon(&["--lockstep", "--config", cfg]);
        rig.wait_ready(Duration::from_secs(20));
        (rig, cmds)
    };
    let (disturbed, cmds_a) = start("misuse-a");
    let (quiet, cmds_b) = start("misuse-b");
    let requests = misuse(&disturbed, 3);
    assert_unchanged(&disturbed, 1.0);
    // Let the undisturbed rig reach the ticks the disturbed one made.
    let last_a = cmds_a.latest().expect("commands of the disturbed rig").tick;
    cmds_b.wait_for(
        0,
        Duration::from_secs(60),
        "the quiet rig catching up",
        |c| c.tick >= last_a,
    );
    let a: std::collections::HashMap<u64, JointVelocityCommand> = cmds_a
        .snapshot()
        .into_iter()
        .map(|s| (s.value.tick, s.value))
        .collect();
    let mut compared = 0;
    for s in cmds_b.snapshot() {
        let b = s.value;
        if let Some(c) = a.get(&b.tick) {
            assert_eq!(
                c.dq.map(f64::to_bits),
                b.dq.map(f64::to_bits),
                "tick {}: the misused daemon commanded {:?}, the quiet one {:?}",
                b.tick,
                c.dq,
                b.dq
            );
            compared += 1;
        }
    }
    for c in a.values() {
        assert_eq!(
            c.joint_seq,
            c.tick + 1,
            "tick {} answered plant sample {} (each sample once, in order)",
            c.tick,
            c.joint_seq
        );
    }
    assert!(
        compared as u64 > last_a / 2,
        "compared {compared} of {last_a} ticks (watchers lost too many)"
    );
    let moving = a.values().filter(|c| max_abs(&c.dq) > 1e-6).count();
    assert!(
        moving > 100,
        "the compared run was servoing ({moving} moving ticks)"
    );
    drop(quiet);
    matrix_row(
        "client misuse (lockstep)",
        0,
        &format!(
            "n/a: {requests} bad requests answered with errors or ignored; {compared} ticks bit for bit equal \
             to an undisturbed run, every plant sample answered once"
        ),
        "client_misuse_gets_errors_and_leaves_the_lockstep_commands_bit_for_bit_unchanged",
    );
}

/// Fraction of ticks whose work (read, compute, publish, serve requests)
/// took more than half the period.
fn slow_tick_fraction(ticks: &[shm_types::Telemetry]) -> f64 {
    let slow = ticks.iter().filter(|t| t.tick_ns > PERIOD_NS / 2).count();
    slow as f64 / ticks.len().max(1) as f64
}

#[test]
fn client_misuse_in_real_time_gets_errors_without_costing_the_loop_its_deadlines() {
    let _serial = one_at_a_time();
    // SCHED_FIFO where granted, so that the machine's own noise does not
    // drown what the requests cost.
    let (rig, cmds) = servoing_rig("misuse-rt", &["--rt-priority", "80"]);
    let telemetry = watch_telemetry(&rig.ns);
    let u = |v: &Value, k: &str| v[k].as_u64().unwrap_or(0);
    let q0 = rig.servoctl_json(&["status"]);
    let t_quiet = now_ns();
    let quiet_start = Instant::now();
    std::thread::sleep(Duration::from_secs(1));
    let quiet_s = quiet_start.elapsed().as_secs_f64();
    let q1 = rig.servoctl_json(&["status"]);
    let t_burst = now_ns();
    let burst_start = Instant::now();
    let requests = misuse(&rig, 20);
    let burst_s = burst_start.elapsed().as_secs_f64();
    let t_end = now_ns();
    let q2 = assert_unchanged(&rig, 0.5);
    let window = |from: u64, to: u64| -> Vec<shm_types::Telemetry> {
        telemetry
            .since(from)
            .into_iter()
            .filter(|t| t.stamp_ns < to)
            .collect()
    };
    let (quiet, burst) = (window(t_quiet, t_burst), window(t_burst, t_end));
    let ticks_burst = u(&q2, "ticks") - u(&q1, "ticks");
    assert!(
        ticks_burst as f64 >= 0.8 * (burst_s * 1e3),
        "the loop kept its 1 kHz pace during the misuse: {ticks_burst} ticks in {burst_s:.2} s"
    );
    let mut sorted: Vec<u64> = burst.iter().map(|t| t.tick_ns).collect();
    sorted.sort_unstable();
    let p99_tick_us = sorted
        .get(sorted.len().saturating_sub(1) * 99 / 100)
        .copied()
        .unwrap_or(0) as f64
        / 1e3;
    let worst_tick_us = sorted.last().copied().unwrap_or(0) as f64 / 1e3;
    assert!(
        p99_tick_us < PERIOD_NS as f64 / 1e3,
        "p99 tick time during the misuse {p99_tick_us:.0} µs must stay under the period"
    );
    // Requests are served inside the tick: if they cost time, slow ticks
    // get more frequent than in the quiet window just before.
    let (slow_quiet, slow_burst) = (slow_tick_fraction(&quiet), slow_tick_fraction(&burst));
    assert!(
        slow_burst <= 2.0 * slow_quiet + 0.01,
        "ticks over half the period: {:.2} % during the misuse vs {:.2} % quiet",
        100.0 * slow_burst,
        100.0 * slow_quiet
    );
    assert_zero_while_faulted(&cmds.since(t_burst));
    rig.wait_status(Duration::from_secs(1), "healthy after the misuse", |s| {
        s["fault_bits"] == 0
    });
    let missed_quiet = u(&q1, "missed_deadlines") - u(&q0, "missed_deadlines");
    let missed_burst = u(&q2, "missed_deadlines") - u(&q1, "missed_deadlines");
    matrix_row(
        "client misuse (real time)",
        0,
        &format!(
            "n/a: {requests} bad requests in {burst_s:.1} s, all refused; missed deadlines {missed_burst} \
             (quiet {quiet_s:.1} s before: {missed_quiet}); slow ticks {:.2} % (quiet {:.2} %); \
             tick time p99 {p99_tick_us:.0} µs, worst {worst_tick_us:.0} µs; RT granted {}",
            100.0 * slow_burst,
            100.0 * slow_quiet,
            q2["rt_granted"]
        ),
        "client_misuse_in_real_time_gets_errors_without_costing_the_loop_its_deadlines",
    );
}

// ------------------------------------------------------------------ load

#[test]
fn cpu_stress_on_both_cores_causes_no_fault_and_no_motion_beyond_the_speed_limits() {
    let _serial = one_at_a_time();
    let mut rig = Rig::new("stress");
    // Real-time priority where granted (root or an rtprio limit); servod
    // reports what it got and the test says so.
    rig.start_plant(&["--rt-priority", "70"]);
    let cmds = watch_commands(&rig.ns);
    let joints = watch_joints(&rig.ns);
    rig.start_daemon(&["--scheme", "classic", "--rt-priority", "80"]);
    let mut s = rig.wait_ready(Duration::from_secs(20));
    let fifo = |s: &Value| {
        s["rt_granted"]
            .as_array()
            .is_some_and(|a| a.iter().any(|x| x == "sched-fifo"))
    };
    let mut age_note = "";
    if !fifo(&s) {
        // Without SCHED_FIFO a busy loop can keep the plant off the CPU
        // for tens of ms: servod then rightly reports stale samples. The
        // claim here is about a rig with real-time priority, so without it
        // the staleness threshold is raised to what CFS guarantees.
        Rig::kill(&mut rig.daemon);
        rig.start_daemon(&["--scheme", "classic", "--max-sample-age-ms", "150"]);
        s = rig.wait_ready(Duration::from_secs(20));
        age_note = "; SCHED_FIFO refused, staleness threshold raised to 150 ms";
    }
    let rt = s["rt_granted"].clone();
    rig.servoctl_json(&["gain", "1.0"]);
    wait_moving(&cmds, now_ns(), "servoing before the stress");
    let s0 = rig.servoctl_json(&["status"]);
    let t0 = now_ns();
    let stolen0 = tests::stolen_s();
    let stress = CpuStress::start(2);
    std::thread::sleep(Duration::from_secs(3));
    let burned: f64 = stress.pids().into_iter().map(tests::cpu_time_s).sum();
    let s1 = rig.servoctl_json(&["status"]);
    drop(stress);
    let t1 = now_ns();
    assert!(
        burned >= 1.0,
        "the two busy loops must really have run ({burned:.2} CPU s in 3 s)"
    );
    let during: Vec<JointVelocityCommand> = cmds
        .since(t0)
        .into_iter()
        .filter(|c| c.stamp_ns <= t1)
        .collect();
    assert!(
        during.len() > 1000,
        "commands recorded under stress: {}",
        during.len()
    );
    let max = dq_max();
    // When the hypervisor stops the whole VM (steal), the plant's samples
    // age with it and the plant's watchdog sees no command: stale or
    // plant-watchdog, with zero velocity, is then the right answer, and the
    // only fault allowed. The stress inside the VM causes none.
    let stolen = tests::stolen_s() - stolen0;
    let stale = fault::JOINT_STALE | fault::SENSOR_STALE | fault::PLANT_WATCHDOG;
    for c in &during {
        if stolen > 0.0 && c.fault != 0 && c.fault & !stale == 0 {
            assert!(
                c.dq.iter().all(|v| *v == 0.0),
                "tick {}: stale after {stolen:.3} s of steal, yet moving",
                c.tick
            );
            continue;
        }
        assert_eq!(
            c.fault,
            0,
            "tick {}: fault {} under CPU stress ({stolen:.3} s stolen by the hypervisor)",
            c.tick,
            fault::describe(c.fault)
        );
        for (i, (v, m)) in c.dq.iter().zip(&max).enumerate() {
            assert!(
                v.abs() <= m * (1.0 + 1e-9),
                "tick {}: joint {i} commanded {v} beyond {m} rad/s",
                c.tick
            );
        }
    }
    for j in joints.since(t0) {
        for (i, (v, m)) in j.dq.iter().zip(&max).enumerate() {
            assert!(
                v.abs() <= m * (1.0 + 1e-9),
                "joint {i} moved at {v} beyond {m} rad/s"
            );
            assert!(
                j.q_min[i] <= j.q[i] && j.q[i] <= j.q_max[i],
                "joint {i} at {} beyond its limits",
                j.q[i]
            );
        }
    }
    let u = |v: &Value, k: &str| v[k].as_u64().unwrap_or(0);
    let missed = u(&s1, "missed_deadlines") - u(&s0, "missed_deadlines");
    let ticks = u(&s1, "ticks") - u(&s0, "ticks");
    matrix_row(
        "CPU stress, 2 busy loops on 2 cores, 3 s",
        0,
        &format!(
            "no fault; commands and motion within the speed limits; {missed} missed deadlines in {ticks} ticks \
             (RT granted: {rt}{age_note}; busy loops burned {burned:.1} CPU s)"
        ),
        "cpu_stress_on_both_cores_causes_no_fault_and_no_motion_beyond_the_speed_limits",
    );
}

// ------------------------------------------------------------------ security

#[test]
fn the_shared_memory_of_a_rig_is_private_to_its_user_and_another_user_cannot_reach_servod() {
    use std::os::unix::fs::PermissionsExt;
    let _serial = one_at_a_time();
    let mut rig = Rig::new("security");
    rig.start_plant(&[]);
    rig.start_daemon(&[]);
    rig.wait_ready(Duration::from_secs(20));
    let pids = [
        ("servod", rig.daemon.as_ref().expect("daemon").pid()),
        ("viper-sim", rig.plant.as_ref().expect("plant").pid()),
    ];
    let mut checked = 0;
    for (who, pid) in pids {
        let files = iox2_shm_files_of(pid);
        assert!(!files.is_empty(), "{who} maps iceoryx2 shared memory");
        for f in files {
            let name = f.to_string_lossy();
            // iceoryx2's machine-wide node counter (16 bytes, no payload)
            // is created world-writable on purpose; see packaging/README.md.
            if name.ends_with(".global_mgmt") {
                continue;
            }
            let mode = std::fs::metadata(&f)
                .unwrap_or_else(|e| panic!("{name}: {e}"))
                .permissions()
                .mode();
            assert_eq!(
                mode & 0o007,
                0,
                "{name} (mapped by {who}) is open to other users: mode {:o}",
                mode & 0o777
            );
            checked += 1;
        }
    }
    assert!(checked > 0, "some shared memory was checked");
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        let nobody = 65534;
        let out = rig
            .servoctl_as(nobody, nobody, &["status", "--json"])
            .expect("servoctl started as nobody");
        assert!(
            !out.status.success(),
            "servoctl as another user must not reach servod; stdout {}",
            String::from_utf8_lossy(&out.stdout)
        );
        rig.servoctl_json(&["status"]);
        println!(
            "security: {checked} shared-memory files private; servoctl as uid {nobody} refused: {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    } else {
        println!(
            "security: {checked} shared-memory files private; the other-user check needs root (skipped)"
        );
    }
}

// ------------------------------------------------------------------ lockstep

/// Simulated duration of the lockstep camera faults, s (20 plant periods).
const LOCKSTEP_FAULT_S: f64 = 0.02;

/// In lockstep the daemon answers a joint sample only together with the
/// camera sample of the same instant. A camera dropout or a frozen camera
/// must still get an answer (a zero command flagged sensor-stale), or the
/// plant waits for ever and the fault, timed in simulated time, never ends.
/// servod gives up on the camera sample after its lockstep grace (the
/// staleness threshold, 20 ms of wall time) once the plant republished the
/// joint sample: every stale answer comes at least that long after the
/// previous command, and answers the next joint sample (the plant steps).
fn lockstep_camera_fault_case(label: &str, test: &str, fault: PlantFault) {
    let mut rig = Rig::new(label);
    rig.start_plant(&["--lockstep"]);
    let cmds = watch_commands(&rig.ns);
    rig.start_daemon(&["--lockstep", "--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(20));
    wait_moving(&cmds, now_ns(), "lockstep servoing");
    let t_inject = now_ns();
    // The plant applies the fault between two steps: the sample it had
    // published (`seq`) is healthy, the next one is the first faulty one.
    let ack = inject_fault_answered(&rig.ns, fault, LOCKSTEP_FAULT_S);
    let last_healthy_seq = ack.joint_state.seq;
    let first = cmds.wait_for(t_inject, Duration::from_secs(5), "sensor-stale", |c| {
        c.fault & fault::SENSOR_STALE != 0
    });
    assert_eq!(max_abs(&first.dq), 0.0, "zero command while stale");
    let back = cmds.wait_for(
        t_inject,
        Duration::from_secs(10),
        "lockstep servoing after 20 ms of simulated fault",
        |c| c.tick > first.tick && healthy_and_moving(c),
    );
    let all = cmds.since(t_inject);
    assert_zero_while_faulted(&all);
    let stale = |c: &&JointVelocityCommand| c.fault & fault::SENSOR_STALE != 0;
    let ticks_late = all
        .iter()
        .filter(|c| c.joint_seq > last_healthy_seq && c.tick < first.tick && !stale(c))
        .count() as u64;
    assert!(
        ticks_late <= MAX_TICKS_LATE,
        "{ticks_late} unflagged ticks answered faulty samples (≤ {MAX_TICKS_LATE})"
    );
    let flagged: Vec<&JointVelocityCommand> = all.iter().filter(stale).collect();
    let last = **flagged.last().expect("flagged commands");
    let n = flagged.len() as u64;
    assert_eq!(
        (
            last.tick - first.tick + 1,
            last.joint_seq - first.joint_seq + 1
        ),
        (n, n),
        "one unbroken run of stale ticks, each answering the next joint sample"
    );
    let fault_ticks = (LOCKSTEP_FAULT_S * 1e9 / PERIOD_NS as f64).round() as u64;
    assert!(
        (fault_ticks - 2..=fault_ticks).contains(&n),
        "a fault of {fault_ticks} simulated periods flags {n} ticks"
    );
    // Every stale answer waited the grace (wall time) after the command
    // before it, so none was taken for a merely slow camera sample.
    let mut gaps_ms = Vec::new();
    for c in &flagged {
        let prev = all
            .iter()
            .rev()
            .find(|p| p.tick < c.tick)
            .expect("a command before each stale one");
        let gap = c.stamp_ns - prev.stamp_ns;
        assert!(
            gap >= MAX_AGE_NS,
            "tick {}: answered stale {:.1} ms after the previous command (grace 20 ms)",
            c.tick,
            gap as f64 / 1e6
        );
        gaps_ms.push(gap as f64 / 1e6);
    }
    let worst_gap = gaps_ms.iter().fold(0.0_f64, |m, g| m.max(*g));
    let mean_gap = gaps_ms.iter().sum::<f64>() / gaps_ms.len() as f64;
    matrix_row(
        &format!("{fault:?} in lockstep → sensor-stale"),
        ticks_late,
        &format!(
            "yes, by itself: {n} stale ticks (fault of {fault_ticks} simulated periods), each \
             {mean_gap:.1} ms of wall time on average (worst {worst_gap:.1} ms, grace 20 ms); \
             moving {} ticks / {:.2} ms after the last flagged one; first flagged {:.1} ms after \
             the injection request; watcher lost {} commands",
            back.tick - last.tick,
            (back.stamp_ns - last.stamp_ns) as f64 / 1e6,
            first.stamp_ns.saturating_sub(t_inject) as f64 / 1e6,
            cmds.gaps()
        ),
        test,
    );
}

#[test]
fn in_lockstep_a_camera_dropout_is_answered_with_zero_velocity_and_servoing_resumes() {
    let _serial = one_at_a_time();
    lockstep_camera_fault_case(
        "lockstep-dropout",
        "in_lockstep_a_camera_dropout_is_answered_with_zero_velocity_and_servoing_resumes",
        PlantFault::SensorDropout,
    );
}

#[test]
fn in_lockstep_a_frozen_camera_is_answered_with_zero_velocity_and_servoing_resumes() {
    let _serial = one_at_a_time();
    lockstep_camera_fault_case(
        "lockstep-frozen",
        "in_lockstep_a_frozen_camera_is_answered_with_zero_velocity_and_servoing_resumes",
        PlantFault::SensorFrozen,
    );
}

// ------------------------------------------------------------------ service

#[test]
fn sigterm_stops_servod_with_zero_velocity_before_the_watchdog_and_exit_code_0() {
    let _serial = one_at_a_time();
    let (mut rig, cmds) = servoing_rig("sigterm", &[]);
    let joints = watch_joints(&rig.ns);
    joints.wait_for(now_ns(), Duration::from_secs(10), "the arm moving", |j| {
        max_abs(&j.dq) > 1e-6
    });
    let t_term = now_ns();
    let mut daemon = rig.daemon.take().expect("daemon");
    daemon.signal(libc::SIGTERM);
    let status = daemon
        .wait_exit(Duration::from_secs(5))
        .expect("servod stops on SIGTERM");
    assert_eq!(status.code(), Some(0), "a clean stop exits 0");
    std::thread::sleep(Duration::from_millis(20));
    let last = cmds.latest().expect("commands");
    assert_eq!(
        max_abs(&last.dq),
        0.0,
        "the last command servod published is zero velocity"
    );
    // The plant stopped because of that command, not because of its watchdog.
    let stopped = joints.wait_for(t_term, Duration::from_secs(1), "the arm stopping", |j| {
        max_abs(&j.dq) == 0.0
    });
    assert_eq!(
        stopped.plant_flags & shm_types::plant_flag::WATCHDOG,
        0,
        "the arm stopped on servod's zero command, before the watchdog tripped"
    );
}
