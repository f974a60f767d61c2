//! `viper-sim --latency-out FILE`: the run report written on exit, and the
//! measurement restart on SIGUSR1 that `servoctl bench` uses to open its window.

use sim_plant::run::{PlantRunReport, RUN_REPORT_FORMAT};
use std::process::Command;
use std::time::{Duration, Instant};

fn namespace(label: &str) -> String {
    format!("t-report-{label}-{}", std::process::id())
}

fn read_report(path: &std::path::Path) -> PlantRunReport {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{} not written: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("not a run report ({e}): {text}"))
}

#[test]
fn the_run_report_is_written_on_exit_with_the_plant_statistics() {
    let path = std::env::temp_dir().join(format!("viper-sim-report-{}.json", std::process::id()));
    let _ = std::fs::remove_file(&path);
    let out = Command::new(env!("CARGO_BIN_EXE_viper-sim"))
        .args([
            "--namespace",
            &namespace("exit"),
            "--duration-s",
            "0.4",
            "--log-level",
            "warn",
        ])
        .arg("--latency-out")
        .arg(&path)
        .output()
        .expect("viper-sim runs");
    assert!(
        out.status.success(),
        "clean exit: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = read_report(&path);
    assert_eq!(r.format, RUN_REPORT_FORMAT, "format tag");
    assert!(!r.lockstep, "real-time run");
    assert!(
        (250..=420).contains(&r.ticks),
        "≈ 400 ticks in 0.4 s, got {}",
        r.ticks
    );
    assert_eq!(
        r.wake_late_ns.count, r.ticks,
        "one wake-up lateness per tick"
    );
    assert_eq!(
        r.end_to_end_ns.count, 0,
        "no daemon, no command, no latency"
    );
    assert_eq!(r.rt.requested, 0, "no real-time option was requested");
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_priority_outside_1_to_99_is_refused_before_the_plant_starts() {
    let out = Command::new(env!("CARGO_BIN_EXE_viper-sim"))
        .args(["--namespace", &namespace("prio"), "--duration-s", "0.2"])
        .args(["--rt-priority", "120"])
        .output()
        .expect("viper-sim runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "a usage error: {stderr}");
    assert!(stderr.contains("--rt-priority"), "names the flag: {stderr}");
}

#[test]
fn sigusr1_restarts_the_measurement() {
    let path = std::env::temp_dir().join(format!("viper-sim-usr1-{}.json", std::process::id()));
    let _ = std::fs::remove_file(&path);
    let mut child = Command::new(env!("CARGO_BIN_EXE_viper-sim"))
        .args([
            "--namespace",
            &namespace("usr1"),
            "--duration-s",
            "1.0",
            "--log-level",
            "warn",
        ])
        .arg("--latency-out")
        .arg(&path)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("viper-sim starts");
    std::thread::sleep(Duration::from_millis(600));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGUSR1) };
    let started = Instant::now();
    let status = child.wait().expect("viper-sim exits");
    assert!(status.success(), "clean exit after its duration");
    let r = read_report(&path);
    let window_ms = started.elapsed().as_millis() as u64;
    assert!(
        r.ticks <= window_ms + 20 && r.ticks < 700,
        "only the ticks after SIGUSR1 count: {} ticks, {window_ms} ms after the signal",
        r.ticks
    );
    assert!(r.ticks > 0, "the loop went on after the restart");
    let _ = std::fs::remove_file(&path);
}
