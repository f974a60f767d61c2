//! Reproducibility through the real binaries: two lockstep runs of
//! `viper-sim` + `servod --record` give bit-identical command streams, and a
//! run recorded in real-time mode (with client requests) replays bit for bit
//! with `servod replay`.

use daemon::record::replay::read_commands;
use serde_json::Value;
use shm_types::JointVelocityCommand;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use tests::{bin, temp_file, Rig};

/// Simulated seconds of each lockstep run (1 kHz: ticks = 1000 × this).
const SIM_S: f64 = 1.5;

fn recording(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servod-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    let _ = std::fs::remove_file(&path);
    path
}

/// Stops the daemon with SIGINT and checks it exits cleanly.
fn stop_daemon(rig: &mut Rig) {
    let d = rig.daemon.as_mut().expect("daemon started");
    d.signal(libc::SIGINT);
    let status = d.wait_exit(Duration::from_secs(20));
    let stderr = d.stderr();
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(0),
        "servod must stop cleanly: {stderr}"
    );
    assert!(
        !stderr.contains("ring full"),
        "no record dropped by the recorder: {stderr}"
    );
}

fn replay(path: &Path) -> (Option<i32>, Value) {
    let out = Command::new(bin("servod"))
        .args(["replay", "--json"])
        .arg(path)
        .output()
        .expect("run servod replay");
    let report = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "servod replay printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out.status.code(), report)
}

/// A lockstep run of `SIM_S` simulated seconds, recorded into `path`.
fn lockstep_run(label: &str, path: &Path) -> Vec<JointVelocityCommand> {
    let cfg = temp_file(
        "determinism.toml",
        "scheme = \"classic\"\n[schemes.classic]\nlambda = 1.5\n",
    );
    let mut rig = Rig::new(label);
    let sim = SIM_S.to_string();
    rig.start_plant(&["--lockstep", "--sim-duration-s", &sim]);
    let (cfg, rec) = (cfg.to_str().expect("utf-8"), path.to_str().expect("utf-8"));
    rig.start_daemon(&["--lockstep", "--config", cfg, "--record", rec]);
    let plant = rig.plant.as_mut().expect("plant");
    let status = plant.wait_exit(Duration::from_secs(60));
    assert!(
        status.is_some_and(|s| s.success()),
        "viper-sim ends after {SIM_S} s of simulated time: {}",
        plant.stderr()
    );
    stop_daemon(&mut rig);
    read_commands(path).expect("read the recording")
}

/// What must be identical between two lockstep runs: everything but the
/// wall-clock stamps (the command's own and the echoed sample stamps).
fn deterministic_part(
    c: &JointVelocityCommand,
) -> (u64, u64, u32, [u64; shm_types::MAX_JOINTS], u64, u64) {
    (
        c.seq,
        c.tick,
        c.fault,
        c.dq.map(f64::to_bits),
        c.joint_seq,
        c.sensor_seq,
    )
}

#[test]
fn two_lockstep_runs_of_the_real_binaries_record_bit_identical_command_streams() {
    let (pa, pb) = (recording("lockstep-a.mcap"), recording("lockstep-b.mcap"));
    let a = lockstep_run("det-a", &pa);
    let b = lockstep_run("det-b", &pb);
    let expected = (SIM_S * 1000.0) as usize;
    assert!(
        a.len() >= expected && b.len() >= expected,
        "each run answers every sample: {} and {} commands, {expected} expected",
        a.len(),
        b.len()
    );
    for (x, y) in a.iter().zip(&b).take(expected) {
        assert_eq!(
            deterministic_part(x),
            deterministic_part(y),
            "tick {}: the two runs' commands differ",
            x.tick
        );
    }
    let moving = a.iter().filter(|c| c.dq.iter().any(|v| *v != 0.0)).count();
    assert!(
        moving > expected / 2,
        "the runs servo the arm ({moving} non-zero commands)"
    );
    for p in [&pa, &pb] {
        let (code, r) = replay(p);
        assert_eq!(code, Some(0), "a lockstep recording replays exactly: {r}");
        let _ = std::fs::remove_file(p);
    }
}

#[test]
fn a_real_time_run_of_the_real_binaries_replays_bit_exactly() {
    let path = recording("realtime.mcap");
    let mut rig = Rig::new("det-rt");
    rig.start_plant(&[]);
    let rec = path.to_str().expect("utf-8");
    rig.start_daemon(&["--scheme", "classic", "--record", rec]);
    rig.wait_ready(Duration::from_secs(20));
    rig.servoctl_json(&["gain", "0.8"]);
    std::thread::sleep(Duration::from_millis(400));
    rig.servoctl_json(&["switch", "hold"]);
    std::thread::sleep(Duration::from_millis(200));
    rig.servoctl_json(&["switch", "classic"]);
    std::thread::sleep(Duration::from_millis(600));
    stop_daemon(&mut rig);
    let (code, r) = replay(&path);
    assert_eq!(
        code,
        Some(0),
        "the real-time recording replays exactly: {r}"
    );
    assert_eq!(r["matched"], true, "every command matches: {r}");
    assert_eq!(r["mode"], "realtime", "recorded in real-time mode: {r}");
    let ticks = r["ticks"].as_u64().unwrap_or(0);
    assert!(ticks > 1000, "more than a second of ticks: {r}");
    assert!(
        r["requests_applied"].as_u64().unwrap_or(0) >= 4,
        "status, gain and both switches were recorded and re-applied: {r}"
    );
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "real-time recording: {ticks} ticks, {bytes} bytes, {:.0} bytes/s at 1 kHz",
        bytes as f64 * 1000.0 / ticks as f64
    );
    let _ = std::fs::remove_file(&path);
}
