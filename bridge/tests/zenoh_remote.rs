//! `servoctl --remote` through a real `servod-bridge`: two Zenoh peers on
//! 127.0.0.1 in front of a real lockstep rig (viper-sim + servod). Remote
//! commands must print what local ones print, refusals must say why, and
//! telemetry must arrive at the bridge's rate.

mod common;

use common::{json_lines, lockstep_rig, remote, remote_json, token_file, Bridge};
use serde_json::Value;
use std::time::{Duration, Instant};
use zenoh::Wait;

fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn remote_status_params_and_text_output_match_the_local_ones() {
    let rig = lockstep_rig("br-status");
    let bridge = Bridge::start(&rig, &[]);
    let before = rig.servoctl_json(&["status"]);
    let remote_status = remote_json(&rig, &bridge.endpoint, &["status"]);
    let after = rig.servoctl_json(&["status"]);
    for key in [
        "namespace",
        "pid",
        "scheme",
        "fault_bits",
        "lockstep",
        "period_ms",
        "lambda_per_s",
        "rt_requested",
        "rt_granted",
        "target_translation_m",
        "target_thetau_rad",
        "rejected_samples",
    ] {
        assert_eq!(
            remote_status[key], before[key],
            "{key}: remote {remote_status}\nlocal {before}"
        );
    }
    let (t0, t, t1) = (
        u(&before, "ticks"),
        u(&remote_status, "ticks"),
        u(&after, "ticks"),
    );
    assert!(
        t0 <= t && t <= t1,
        "remote ticks {t} between the local ones {t0} and {t1}"
    );
    assert_eq!(
        remote_status.as_object().map(|o| o.len()),
        before.as_object().map(|o| o.len()),
        "the same JSON fields"
    );

    // Text: the same rows; only the counters that move may differ.
    let local_text = String::from_utf8_lossy(&rig.servoctl(&["status"]).stdout).into_owned();
    let remote_out = remote(&rig, &bridge.endpoint, &["status"]);
    assert!(remote_out.status.success(), "{}", stderr(&remote_out));
    let remote_text = String::from_utf8_lossy(&remote_out.stdout).into_owned();
    let stable = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| {
                !["ticks", " up ", "error ", "worst compute"]
                    .iter()
                    .any(|moving| l.contains(moving))
            })
            .map(str::to_string)
            .collect()
    };
    assert_eq!(
        stable(&remote_text),
        stable(&local_text),
        "status text\nremote:\n{remote_text}\nlocal:\n{local_text}"
    );

    // Params are static: byte for byte, text and JSON.
    for args in [&["params"][..], &["params", "gpm"], &["params", "--json"]] {
        let local = rig.servoctl(args);
        let far = remote(&rig, &bridge.endpoint, args);
        assert!(far.status.success(), "remote {args:?}: {}", stderr(&far));
        assert_eq!(
            String::from_utf8_lossy(&far.stdout),
            String::from_utf8_lossy(&local.stdout),
            "servoctl {args:?} remote vs local"
        );
    }
}

#[test]
fn remote_switch_gain_and_set_are_acknowledged_when_control_is_allowed() {
    let rig = lockstep_rig("br-allow");
    let bridge = Bridge::start(&rig, &["--allow-control"]);
    let ack = remote_json(&rig, &bridge.endpoint, &["switch", "hold"]);
    assert_eq!(ack["ok"], true, "switch acknowledged: {ack}");
    assert_eq!(ack["request"], "switch", "the ack names the request: {ack}");
    assert!(u(&ack, "applied_tick") > 0, "applied at a tick: {ack}");
    let s = rig.servoctl_json(&["status"]);
    assert_eq!(s["scheme"], "hold", "the local daemon switched: {s}");

    let out = remote(&rig, &bridge.endpoint, &["switch", "classic"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout).starts_with("ok: "),
        "text ack as locally: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    remote_json(&rig, &bridge.endpoint, &["gain", "0.7"]);
    let s = rig.servoctl_json(&["status"]);
    assert_eq!(s["lambda_per_s"], 0.7, "gain applied: {s}");
    remote_json(
        &rig,
        &bridge.endpoint,
        &["set", "classic.interaction", "mean"],
    );
    let p = rig.servoctl_json(&["params", "classic"]);
    let interaction = p
        .as_array()
        .and_then(|rows| rows.iter().find(|r| r["name"] == "classic.interaction"))
        .unwrap_or_else(|| panic!("classic.interaction listed: {p}"));
    assert_eq!(
        interaction["choice"], "mean",
        "choice set remotely: {interaction}"
    );

    // A request servod itself refuses is refused the same way remotely.
    let local = rig.servoctl(&["switch", "no-such-scheme"]);
    let far = remote(&rig, &bridge.endpoint, &["switch", "no-such-scheme"]);
    assert_eq!(
        far.status.code(),
        Some(2),
        "exit 2 as locally: {}",
        stderr(&far)
    );
    assert_eq!(stderr(&far), stderr(&local), "servod's message, unchanged");
}

#[test]
fn a_read_only_bridge_refuses_remote_switch_with_a_clear_error() {
    let rig = lockstep_rig("br-readonly");
    let bridge = Bridge::start(&rig, &[]);
    for args in [
        &["switch", "hold"][..],
        &["gain", "0.9"],
        &["set", "classic.lambda", "0.9"],
    ] {
        let out = remote(&rig, &bridge.endpoint, args);
        let err = stderr(&out);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: refused → exit 2: {err}"
        );
        assert!(err.contains("read-only"), "{args:?} says why: {err}");
        assert!(
            err.contains("--allow-control"),
            "{args:?} says how to fix it: {err}"
        );
    }
    let s = rig.servoctl_json(&["status"]);
    assert_eq!(s["scheme"], "classic", "nothing changed: {s}");
    assert_eq!(s["lambda_per_s"], 0.5, "gain unchanged: {s}");
}

#[test]
fn with_a_token_file_only_the_matching_token_may_switch() {
    let rig = lockstep_rig("br-token");
    let good = token_file("bridge-good-token", "correct horse\n");
    let bad = token_file("bridge-bad-token", "battery staple\n");
    let bridge = Bridge::start(&rig, &["--allow-control", "--token-file", &good]);

    let wrong = remote(
        &rig,
        &bridge.endpoint,
        &["--token-file", &bad, "switch", "hold"],
    );
    let err = stderr(&wrong);
    assert_eq!(wrong.status.code(), Some(2), "wrong token → exit 2: {err}");
    assert!(err.contains("wrong access token"), "says why: {err}");

    let missing = remote(&rig, &bridge.endpoint, &["switch", "hold"]);
    let err = stderr(&missing);
    assert_eq!(missing.status.code(), Some(2), "no token → exit 2: {err}");
    assert!(err.contains("--token-file"), "says how to fix it: {err}");
    assert_eq!(
        rig.servoctl_json(&["status"])["scheme"],
        "classic",
        "refused requests changed nothing"
    );

    let ok = remote_json(
        &rig,
        &bridge.endpoint,
        &["--token-file", &good, "switch", "hold"],
    );
    assert_eq!(ok["ok"], true, "the right token passes: {ok}");
    assert_eq!(rig.servoctl_json(&["status"])["scheme"], "hold", "switched");
    let read = remote(&rig, &bridge.endpoint, &["status"]);
    assert!(
        read.status.success(),
        "reading needs no token: {}",
        stderr(&read)
    );
}

#[test]
fn remote_watch_receives_telemetry_at_the_decimated_rate() {
    let rig = lockstep_rig("br-watch");
    let bridge = Bridge::start(&rig, &["--rate", "50"]);
    let out = remote(
        &rig,
        &bridge.endpoint,
        &["watch", "--json", "--count", "40"],
    );
    assert!(out.status.success(), "remote watch: {}", stderr(&out));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 40, "--count 40");
    let stamps: Vec<u64> = lines.iter().map(|l| u(l, "stamp_ns")).collect();
    let mut gaps: Vec<u64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_unstable();
    let (min, median) = (gaps[0], gaps[gaps.len() / 2]);
    assert!(
        min >= 20_000_000,
        "at 50 Hz no two samples are closer than 20 ms of loop time; min gap {min} ns"
    );
    assert!(
        median < 30_000_000,
        "the rate is reached: median gap {median} ns (expected about 20 ms)"
    );
    let ticks: Vec<u64> = lines.iter().map(|l| u(l, "tick")).collect();
    assert!(
        ticks.windows(2).all(|w| w[1] > w[0]),
        "ticks increase: {ticks:?}"
    );
    for key in ["scheme", "q_rad", "points_px", "weights", "compute_ns"] {
        assert!(!lines[0][key].is_null(), "{key} present: {}", lines[0]);
    }

    // Text watch works too, decimated further by --rate.
    let out = remote(
        &rig,
        &bridge.endpoint,
        &["watch", "--rate", "10", "--count", "3"],
    );
    assert!(out.status.success(), "text watch: {}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 3, "three lines: {text}");
    assert!(
        text.lines().all(|l| l.starts_with("tick ")),
        "watch lines: {text}"
    );
}

#[test]
fn the_status_queryable_answers_status_json_with_the_bridge_counters() {
    let rig = lockstep_rig("br-query");
    let bridge = Bridge::start(&rig, &["--rate", "100"]);
    let mut config = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", "[]".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        ("connect/endpoints", format!("[\"{}\"]", bridge.endpoint)),
    ] {
        config.insert_json5(k, &v).expect("zenoh config");
    }
    let session = zenoh::open(config).wait().expect("zenoh session");
    let key = format!("servod/{}/status", rig.ns);
    let start = Instant::now();
    let reply = loop {
        let replies = session
            .get(&key)
            .timeout(Duration::from_secs(3))
            .wait()
            .expect("get");
        if let Ok(r) = replies.recv() {
            break r;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no reply on {key}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let sample = reply.result().expect("status reply, not an error");
    let v: Value = serde_json::from_slice(&sample.payload().to_bytes()).expect("JSON");
    assert_eq!(
        v["namespace"],
        rig.ns.as_str(),
        "status fields at top level: {v}"
    );
    assert_eq!(v["scheme"], "classic", "scheme: {v}");
    assert_eq!(
        v["bridge"]["allow_control"], false,
        "read-only by default: {v}"
    );
    assert_eq!(v["bridge"]["rate_hz"], 100.0, "rate: {v}");
    assert!(
        v["bridge"]["counters"]["received"].as_u64().unwrap_or(0) > 0,
        "the bridge reads telemetry: {v}"
    );
    // And the telemetry key carries watch --json records.
    let sub = session
        .declare_subscriber(format!("servod/{}/telemetry", rig.ns))
        .wait()
        .expect("subscriber");
    let s = sub
        .recv_timeout(Duration::from_secs(5))
        .expect("subscriber alive")
        .expect("a telemetry sample within 5 s");
    let t: Value = serde_json::from_slice(&s.payload().to_bytes()).expect("JSON telemetry");
    assert!(u(&t, "tick") > 0, "a watch --json record: {t}");
    assert_eq!(
        s.encoding().to_string(),
        "application/json",
        "declared as JSON"
    );
}

#[test]
fn without_a_bridge_remote_commands_fail_fast_with_exit_code_one() {
    let rig = tests::Rig::new("br-none");
    let nobody = format!("tcp/127.0.0.1:{}", common::free_port());
    let start = Instant::now();
    let out = remote(&rig, &nobody, &["status"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "no bridge → exit 1: {err}");
    assert!(
        err.contains("cannot reach servod-bridge"),
        "says what failed: {err}"
    );
    assert!(
        start.elapsed() < Duration::from_secs(12),
        "fails within the helper's timeout, took {:?}",
        start.elapsed()
    );
    let out = remote(&rig, &nobody, &["joints"]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "joints is refused with --remote"
    );
    assert!(
        stderr(&out).contains("not available with --remote"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn a_bridge_for_another_namespace_is_reported_as_no_bridge_for_this_one() {
    let rig = lockstep_rig("br-other");
    let bridge = Bridge::start(&rig, &[]);
    let other = tests::Rig::new("br-other-ns");
    let out = remote(&other, &bridge.endpoint, &["status"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "exit 1: {err}");
    assert!(
        err.contains(&format!("no servod-bridge serves namespace {}", other.ns)),
        "names the namespace: {err}"
    );
}

#[test]
fn a_bridge_without_servod_behind_it_says_so_with_exit_code_one() {
    let rig = tests::Rig::new("br-nodaemon");
    let bridge = Bridge::spawn(&rig, &[]);
    let start = Instant::now();
    let err = loop {
        let out = remote(&rig, &bridge.endpoint, &["status"]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "exit 1: {err}");
        if err.contains("no servod on namespace") {
            break err;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the bridge never reported the missing servod: {err}"
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    assert!(
        err.contains(&format!("servod-bridge for namespace {}", rig.ns)),
        "says who reports it: {err}"
    );
}
