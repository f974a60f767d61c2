//! franka-plant refuses bad settings before it touches a robot, and a robot
//! it cannot reach is a clear error, not a hang. (These tests also make
//! `cargo test` build the binary that `tests/tests/franka_sim.rs` starts.)

use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn franka_plant(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_franka-plant"))
        .args(args)
        .output()
        .expect("start franka-plant")
}

fn refused(args: &[&str], names: &str) {
    let out = franka_plant(&[&["--host", "127.0.0.1"], args].concat());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?}: exit code 2; {stderr}"
    );
    assert!(
        stderr.contains(names),
        "{args:?}: the error names {names}: {stderr}"
    );
}

#[test]
fn out_of_range_limits_and_timing_are_refused_with_the_flag_named() {
    refused(&["--velocity-scale", "1.5"], "--velocity-scale");
    refused(&["--acceleration-scale", "0"], "--acceleration-scale");
    refused(&["--jerk-scale", "NaN"], "--jerk-scale");
    refused(&["--watchdog-ms", "0.5"], "--watchdog-ms");
    refused(&["--watchdog-ms", "inf"], "--watchdog-ms");
    refused(&["--answer-wait-us", "900"], "--answer-wait-us");
    refused(&["--realtime", "sometimes"], "--realtime");
}

#[test]
fn a_robot_that_does_not_answer_is_a_clear_error_within_seconds() {
    // A port nobody listens on: the FCI connection is refused at once.
    let free = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = free.local_addr().expect("address").port();
    drop(free);
    let host = format!("127.0.0.1:{port}");
    let t0 = Instant::now();
    let out = franka_plant(&["--host", &host, "--realtime", "ignore"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "exit code 1: {stderr}");
    assert!(
        stderr.contains("cannot connect to the robot at") && stderr.contains(&host),
        "the error names the robot: {stderr}"
    );
    assert!(
        t0.elapsed() < Duration::from_secs(20),
        "no hang: {:?}",
        t0.elapsed()
    );
}
