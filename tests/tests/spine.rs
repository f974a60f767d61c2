//! End to end through the real binaries: plant → iceoryx2 → servod → plant,
//! with servoctl attached. Each test has its own namespace.

use serde_json::Value;
use shm_types::PlantFault;
use std::time::{Duration, Instant};
use tests::{inject_fault, max_abs, temp_file, JointWatcher, Rig};

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

/// Starts a lockstep rig servoing with `classic` at λ = `lambda`.
fn lockstep_rig(label: &str, plant_args: &[&str], lambda: &str) -> Rig {
    let mut rig = Rig::new(label);
    rig.start_plant(&[&["--lockstep"], plant_args].concat());
    rig.start_daemon(&["--lockstep", "--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(20));
    rig.servoctl_json(&["gain", lambda]);
    rig
}

fn wait_converged(rig: &Rig, timeout: Duration) -> Value {
    rig.wait_status(timeout, "classic convergence below 0.5 px", |s| {
        f(s, "error_px") < 0.5 && s["fault_bits"] == 0
    })
}

#[test]
fn classic_converges_in_lockstep_from_the_default_pose() {
    let rig = lockstep_rig("conv-default", &[], "1.5");
    let s = wait_converged(&rig, Duration::from_secs(120));
    assert!(
        f(&s, "error_px") < 0.5,
        "final error {} px",
        f(&s, "error_px")
    );
}

#[test]
fn classic_converges_from_a_20_cm_30_degree_displacement() {
    // Desired: target 0.5 m ahead, aligned. Start: 0.19 m away and 29° off
    // (mostly about the optical axis), all four points in the image.
    let cfg = temp_file(
        "displaced.toml",
        "[target]\nc_t_o_m = [0.06, -0.04, 0.68]\nc_thetau_o_rad = [0.15, -0.1, 0.47]\n",
    );
    let rig = lockstep_rig(
        "conv-displaced",
        &["--config", cfg.to_str().expect("utf-8 path")],
        "1.5",
    );
    let s = wait_converged(&rig, Duration::from_secs(120));
    assert!(
        f(&s, "error_px") < 0.5,
        "final error {} px",
        f(&s, "error_px")
    );
}

#[test]
fn switching_to_hold_and_back_is_acknowledged_and_unknown_schemes_are_rejected() {
    let rig = lockstep_rig("switch", &[], "1.0");
    let ack = rig.servoctl_json(&["switch", "hold"]);
    assert_eq!(
        ack["ok"], true,
        "switch to hold must be acknowledged: {ack}"
    );
    let at = ack["applied_tick"].as_u64().expect("applied_tick");
    let s = rig.servoctl_json(&["status"]);
    assert_eq!(s["scheme"], "hold", "status must show the new scheme");
    assert!(
        s["ticks"].as_u64().unwrap_or(0) >= at,
        "the switch happened at a tick boundary"
    );
    // Hold commands zero: the arm stops moving within the blend time.
    let watcher = JointWatcher::start(&rig.ns);
    std::thread::sleep(Duration::from_millis(800));
    let j = watcher.latest().expect("joint samples");
    assert!(
        max_abs(&j.dq) < 1e-9,
        "hold must command zero velocity, plant moves at {:?}",
        j.dq
    );
    let back = rig.servoctl_json(&["switch", "classic"]);
    assert_eq!(back["ok"], true, "switch back: {back}");

    let out = rig.servoctl(&["switch", "warp-drive"]);
    assert!(!out.status.success(), "an unknown scheme must fail");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("classic") && err.contains("hold"),
        "the error lists schemes: {err}"
    );
    let before = rig.servoctl_json(&["status"])["ticks"]
        .as_u64()
        .expect("ticks");
    std::thread::sleep(Duration::from_millis(300));
    let after = rig.servoctl_json(&["status"]);
    assert!(
        after["ticks"].as_u64().expect("ticks") > before,
        "the loop keeps running"
    );
    assert_eq!(
        after["scheme"], "classic",
        "a rejected switch changes nothing"
    );
}

#[test]
fn killing_servod_stops_the_plant_by_its_watchdog_within_20_ms() {
    let mut rig = Rig::new("watchdog");
    rig.start_plant(&[]);
    rig.start_daemon(&["--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(20));
    let watcher = JointWatcher::start(&rig.ns);
    let start = Instant::now();
    while watcher.latest().is_none_or(|j| max_abs(&j.dq) < 1e-4) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "the arm never moved under classic"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let killed_ns = tests::now_ns();
    rig.daemon.as_ref().expect("daemon").signal(libc::SIGKILL);
    std::thread::sleep(Duration::from_millis(300));
    let stopped = watcher
        .snapshot()
        .into_iter()
        .find(|j| j.stamp_ns > killed_ns && max_abs(&j.dq) == 0.0)
        .expect("the plant never stopped after the daemon died");
    let after_ms = (stopped.stamp_ns - killed_ns) as f64 / 1e6;
    assert!(
        after_ms <= 20.0,
        "joint velocities reached zero {after_ms:.1} ms after SIGKILL"
    );
    assert!(
        stopped.plant_flags & shm_types::plant_flag::WATCHDOG != 0,
        "watchdog flag set"
    );
}

#[test]
fn a_non_finite_sensor_sample_gives_zero_velocity_and_a_fault_in_status() {
    let mut rig = Rig::new("nan");
    rig.start_plant(&[]);
    rig.start_daemon(&["--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(20));
    let watcher = JointWatcher::start(&rig.ns);
    inject_fault(&rig.ns, PlantFault::SensorNan, 2.0);
    let s = rig.wait_status(Duration::from_secs(2), "non-finite fault in status", |s| {
        s["faults"]
            .as_array()
            .is_some_and(|f| f.iter().any(|x| x == "non-finite-input"))
    });
    assert_eq!(
        s["scheme"], "classic",
        "the scheme is kept during the fault"
    );
    std::thread::sleep(Duration::from_millis(100));
    let j = watcher.latest().expect("joint samples");
    assert!(
        max_abs(&j.dq) == 0.0,
        "zero velocity during the fault, got {:?}",
        j.dq
    );
    // The fault clears by itself when the samples are good again.
    rig.wait_status(
        Duration::from_secs(6),
        "recovery after the NaN fault",
        |s| s["fault_bits"] == 0,
    );
}
