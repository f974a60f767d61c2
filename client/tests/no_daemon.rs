//! With no servod on a namespace, every command that needs it fails fast
//! (under 2 s) with exit code 1 and a message that says how to start it;
//! invalid arguments are refused with exit code 2 before anything is sent.

use std::process::{Command, Output};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// A namespace no other test or rig uses.
fn unique_namespace(tag: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("t-{tag}-{}-{nanos}", std::process::id())
}

/// Runs servoctl with `args` on a fresh namespace; returns output, elapsed, namespace.
fn servoctl(tag: &str, args: &[&str]) -> (Output, Duration, String) {
    let ns = unique_namespace(tag);
    let t0 = Instant::now();
    let output = Command::new(env!("CARGO_BIN_EXE_servoctl"))
        .arg("--namespace")
        .arg(&ns)
        .args(args)
        .env_remove("IOX2_LOG_LEVEL")
        .output()
        .expect("servoctl starts");
    (output, t0.elapsed(), ns)
}

fn assert_fails_fast_naming_servod(tag: &str, args: &[&str]) {
    let (output, elapsed, ns) = servoctl(tag, args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        elapsed < Duration::from_secs(2),
        "{args:?} took {elapsed:?}; stderr: {stderr}"
    );
    assert_eq!(
        output.status.code(),
        Some(1),
        "{args:?}: exit 1 for no daemon; stderr: {stderr}"
    );
    let expected = format!("no servod on namespace {ns}: is it running?");
    assert!(
        stderr.contains(&expected),
        "{args:?}: stderr must say {expected:?}, got: {stderr}"
    );
    assert!(
        stderr.contains(&format!("servod --namespace {ns}")),
        "{args:?}: stderr must tell how to start it: {stderr}"
    );
    assert!(
        output.stdout.is_empty(),
        "{args:?}: nothing on stdout, got {:?}",
        output.stdout
    );
}

#[test]
fn status_without_daemon_fails_within_two_seconds() {
    assert_fails_fast_naming_servod("status", &["status"]);
}

#[test]
fn status_json_without_daemon_fails_within_two_seconds() {
    assert_fails_fast_naming_servod("status-json", &["status", "--json"]);
}

#[test]
fn switch_without_daemon_fails_within_two_seconds() {
    assert_fails_fast_naming_servod("switch", &["switch", "x"]);
}

#[test]
fn watch_without_daemon_fails_within_two_seconds() {
    assert_fails_fast_naming_servod("watch", &["watch", "--count", "1"]);
}

#[test]
fn params_and_gain_without_daemon_fail_within_two_seconds() {
    assert_fails_fast_naming_servod("params", &["params"]);
    assert_fails_fast_naming_servod("gain", &["gain", "0.5"]);
}

#[test]
fn joints_without_plant_fails_naming_viper_sim() {
    let (output, elapsed, ns) = servoctl("joints", &["joints", "--json"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(elapsed < Duration::from_secs(2), "joints took {elapsed:?}");
    assert_eq!(output.status.code(), Some(1), "exit 1; stderr: {stderr}");
    assert!(
        stderr.contains(&format!("no viper-sim on namespace {ns}")),
        "stderr must name the plant: {stderr}"
    );
}

#[test]
fn invalid_arguments_are_refused_with_exit_code_two() {
    let (output, _, _) = servoctl("nan", &["gain", "nan"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        output.status.code(),
        Some(2),
        "NaN gain is refused; stderr: {stderr}"
    );
    assert!(
        stderr.starts_with("error: lambda must be a finite number"),
        "got: {stderr}"
    );

    let output = Command::new(env!("CARGO_BIN_EXE_servoctl"))
        .args(["--namespace", "a/b", "status"])
        .output()
        .expect("servoctl starts");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        output.status.code(),
        Some(2),
        "bad namespace is refused; stderr: {stderr}"
    );
    assert!(
        stderr.contains("invalid namespace \"a/b\""),
        "got: {stderr}"
    );
}

#[test]
fn demo_with_a_missing_daemon_binary_fails_and_says_which_flag_fixes_it() {
    let (output, elapsed, _) = servoctl("demo", &["demo", "--servod", "/nonexistent/servod"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(elapsed < Duration::from_secs(2), "demo took {elapsed:?}");
    assert_eq!(
        output.status.code(),
        Some(2),
        "a usage error: exit 2; stderr: {stderr}"
    );
    assert!(
        stderr.contains("/nonexistent/servod") && stderr.contains("--servod"),
        "stderr must name the path and the flag: {stderr}"
    );
}

#[test]
fn completions_are_generated_for_bash() {
    let output = Command::new(env!("CARGO_BIN_EXE_servoctl"))
        .args(["completions", "bash"])
        .output()
        .expect("servoctl starts");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "completions succeed");
    assert!(
        stdout.contains("servoctl") && stdout.contains("watch"),
        "a bash script: {stdout:.200}"
    );
}
