//! `servod-bench` (what `servoctl bench` runs) against the real binaries: a 2 s run started on a private
//! namespace must produce one JSON document with every figure the issue
//! asks for, with consistent numbers, plus the CSV files and the plot.
//!
//! servod and viper-sim are looked up beside servod-bench (`target/<profile>/`);
//! `cargo test --workspace` builds them (alone: `cargo build -p daemon -p sim_plant`).

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn servod_bench() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_servod-bench"))
}

/// Fails with a remedy when a sibling binary was not built.
fn require_sibling(name: &str) {
    let path = servod_bench().with_file_name(name);
    assert!(
        path.is_file(),
        "{} not found: build it first (`cargo build -p daemon -p sim_plant`, or `cargo test --workspace`)",
        path.display()
    );
}

/// The five quantiles of a distribution, checked ordered, and its count.
fn check_distribution(report: &Value, path: &str) -> (u64, [u64; 5]) {
    let d = report
        .pointer(path)
        .unwrap_or_else(|| panic!("{path} missing in {report:#}"));
    let field = |k: &str| {
        d.get(k)
            .and_then(Value::as_u64)
            .unwrap_or_else(|| panic!("{path}.{k} missing or not an integer: {d}"))
    };
    let count = field("count");
    let q = [
        field("p50_ns"),
        field("p90_ns"),
        field("p99_ns"),
        field("p99_9_ns"),
        field("max_ns"),
    ];
    assert!(
        q.windows(2).all(|w| w[0] <= w[1]),
        "{path}: p50 ≤ p90 ≤ p99 ≤ p99.9 ≤ max, got {q:?}"
    );
    assert!(count > 0, "{path}: something was measured");
    assert!(
        d.get("mean_ns").and_then(Value::as_f64).is_some(),
        "{path}.mean_ns missing"
    );
    (count, q)
}

#[test]
fn a_two_second_bench_reports_every_figure_with_consistent_numbers() {
    require_sibling("servod");
    require_sibling("viper-sim");
    let dir = std::env::temp_dir().join(format!("servoctl-bench-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let csv = dir.join("csv");
    let png = dir.join("latency.png");
    let started = Instant::now();
    let out = Command::new(servod_bench())
        .args([
            "--duration",
            "2",
            "--warmup",
            "0.5",
            "--json",
            "--compare-svd",
            "--timing",
            "clock",
        ])
        .arg("--csv")
        .arg(&csv)
        .arg("--plot")
        .arg(&png)
        .output()
        .expect("servod-bench runs");
    let took = started.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "exit {:?}; stderr:\n{stderr}",
        out.status
    );
    assert!(took < Duration::from_secs(30), "the bench took {took:?}");
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is one JSON document ({e}):\n{}",
            String::from_utf8_lossy(&out.stdout)
        )
    });
    assert_eq!(doc["schema"], "servoctl-bench/2", "document schema tag");
    assert_eq!(
        doc["modes"].as_array().map(Vec::len),
        Some(1),
        "one report for --timing clock"
    );
    let report = doc["modes"][0].clone();
    assert_eq!(report["schema"], "servoctl-bench/2", "schema tag");
    assert_eq!(report["latency"]["timing"], "clock", "the mode measured");
    assert_eq!(report["config"]["scheme"], "classic", "default scheme");
    assert_eq!(report["config"]["features"], 8, "4 points → 8 features");
    assert_eq!(
        report["end_to_end_measured_by"], "viper-sim",
        "measured in the plant"
    );

    let (e2e_count, e2e) = check_distribution(&report, "/end_to_end_latency_ns");
    let (ticks, tick) = check_distribution(&report, "/tick_ns");
    let (_, compute) = check_distribution(&report, "/compute_ns");
    check_distribution(&report, "/wake_jitter_ns");
    check_distribution(&report, "/period_ns");
    check_distribution(&report, "/baselines/timer_floor/wake_jitter_ns");
    check_distribution(&report, "/plant/wake_late_ns");
    check_distribution(&report, "/baselines/compare_svd/faer_ns");
    check_distribution(&report, "/baselines/compare_svd/nalgebra_ns");
    assert!(
        (1000..=2100).contains(&ticks) && (1000..=2100).contains(&e2e_count),
        "about 2000 ticks and commands in 2 s: {ticks} ticks, {e2e_count} commands"
    );
    assert!(
        compute[0] <= tick[0] && compute[4] <= tick[4],
        "compute is part of the tick: compute {compute:?}, tick {tick:?}"
    );
    assert!(
        e2e[0] >= 10_000 && e2e[0] <= 1_500_000,
        "a command answers its sample within ~a period: p50 {} ns",
        e2e[0]
    );

    let rate = &report["rate"];
    let hz = rate["rate_hz"].as_f64().expect("rate_hz");
    assert!(hz > 500.0 && hz < 1100.0, "a 1 kHz loop, got {hz} Hz");
    // Locked to the plant, servod's own grid slews its phase toward the
    // plant's samples (at most 0.5 % of a period per tick, rt/locked.rs);
    // the plant's own grid does not drift, so once locked servod's moves by
    // well under a quarter period over the window (any drift wraps at ±½).
    let drift = rate["deadline_drift_ns"]
        .as_i64()
        .expect("deadline_drift_ns");
    assert!(
        drift.unsigned_abs() <= 250_000,
        "the grid follows the plant's phase, it does not wander: {rate}"
    );
    let within = rate["within_1_percent"]
        .as_bool()
        .expect("within_1_percent");
    eprintln!("rate {hz:.3} Hz, within 1 % of 1000 Hz: {within} (reported, not asserted)");
    for key in ["ticks", "window_s", "mean_period_ns", "nominal_rate_hz"] {
        assert!(rate[key].is_number(), "rate.{key} missing: {rate}");
    }
    for path in [
        "/missed_deadlines",
        "/samples/skipped",
        "/samples/reused",
        "/samples/stale_ticks",
        "/samples/fault_ticks",
        "/telemetry/received",
        "/telemetry/dropped",
        "/plant/missed_deadlines",
        "/baselines/timer_floor/missed_deadlines",
    ] {
        assert!(
            report.pointer(path).and_then(Value::as_u64).is_some(),
            "{path} missing or not a count"
        );
    }
    for path in [
        "/baselines/timer_floor/jitter_ratio_p99",
        "/baselines/timer_floor/jitter_ratio_max",
        "/baselines/compare_svd/ratio_nalgebra_over_faer_p50",
        "/baselines/compare_svd/ratio_nalgebra_over_faer_p99",
    ] {
        let r = report.pointer(path).and_then(Value::as_f64);
        assert!(
            r.is_some_and(|r| r > 0.0),
            "{path} is a positive ratio: {r:?}"
        );
    }
    let diff = report["baselines"]["compare_svd"]["max_abs_diff_rad_s"]
        .as_f64()
        .expect("max_abs_diff_rad_s");
    assert!(
        diff < 1e-9,
        "faer and nalgebra compute the same command: Δ = {diff}"
    );

    let m = &report["machine"];
    assert!(
        m["cpu_model"].as_str().is_some_and(|s| !s.is_empty()),
        "CPU model: {m}"
    );
    assert!(m["cores"].as_u64().is_some_and(|c| c >= 1), "cores: {m}");
    assert!(
        m["kernel"].as_str().is_some_and(|s| !s.is_empty()),
        "kernel: {m}"
    );
    for who in ["servod_rt", "viper_sim_rt", "bench_rt"] {
        for flag in ["sched_fifo", "mlockall", "affinity"] {
            assert!(
                m[who]["granted"][flag].is_boolean() && m[who]["requested"][flag].is_boolean(),
                "machine.{who}.{{requested,granted}}.{flag}: {m}"
            );
        }
    }
    assert!(report["warnings"].is_array(), "warnings list");

    for name in [
        "summary",
        "end_to_end_latency",
        "tick",
        "compute",
        "wake_jitter",
        "bare_loop_wake_jitter",
        "period",
        "compare_svd_faer",
        "compare_svd_nalgebra",
    ] {
        let path = csv.join(format!("{name}.csv"));
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{} not written: {e}", path.display()));
        assert!(text.lines().count() > 1, "{name}.csv has rows");
    }
    assert_png(&png);
    let _ = std::fs::remove_dir_all(&dir);
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{} not drawn: {e}", path.display()));
    assert!(
        bytes.len() > 1000 && &bytes[1..4] == b"PNG",
        "{} is a PNG image",
        path.display()
    );
}

#[test]
fn a_bench_with_a_bad_argument_is_refused_before_starting_anything() {
    let out = Command::new(servod_bench())
        .args(["--points", "40"])
        .output()
        .expect("servod-bench runs");
    assert_eq!(out.status.code(), Some(2), "refused arguments exit with 2");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--points"),
        "the message names the flag: {stderr}"
    );
}

/// Runs `servod-bench` with `args` and returns its JSON document.
fn bench_json(args: &[&str]) -> Value {
    let out = Command::new(servod_bench())
        .args(args)
        .arg("--json")
        .output()
        .expect("servod-bench runs");
    assert!(
        out.status.success(),
        "exit {:?}; stderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON document")
}

#[test]
fn the_timing_modes_are_measured_in_one_run_with_the_latency_decomposed() {
    require_sibling("servod");
    require_sibling("viper-sim");
    let doc = bench_json(&["--duration", "2", "--warmup", "0.5"]);
    let modes = doc["modes"].as_array().expect("modes");
    let names: Vec<&str> = modes
        .iter()
        .map(|m| m["latency"]["timing"].as_str().unwrap_or("?"))
        .collect();
    assert_eq!(
        names,
        ["clock", "locked", "locked-hybrid"],
        "the default measures the three, clock first"
    );
    let p50 = |m: &Value, stage: &str| {
        let (count, q) = check_distribution(m, &format!("/latency/{stage}"));
        assert!(count > 0, "{stage} measured");
        q[0]
    };
    for m in modes {
        for stage in [
            "sample_to_read_ns",
            "read_to_publish_ns",
            "publish_to_receipt_ns",
            "receipt_to_apply_ns",
            "sample_to_receipt_ns",
            "end_to_end_ns",
            "phase_ns",
            "timer_floor_ns",
        ] {
            p50(m, stage);
        }
        assert_eq!(
            m["latency"]["apply"], "arrival",
            "the plant applies on arrival"
        );
    }
    let (clock, locked) = (&modes[0], &modes[1]);
    let ticks = |m: &Value, k: &str| m["latency"][k].as_u64().expect(k);
    assert!(
        ticks(locked, "sample_ticks") > ticks(locked, "deadline_ticks"),
        "locked: most ticks start on a sample: {}",
        locked["latency"]
    );
    assert_eq!(
        ticks(clock, "sample_ticks"),
        0,
        "clock: every tick starts on its deadline"
    );
    // Locked, the tick wakes on the sample instead of at a free-running
    // phase: the typical wait is a wake-up, far below half a period. (Clock
    // mode's wait is its phase to the plant, anywhere in [0, 1 ms) from one
    // run to the next, so the two are not compared.)
    assert!(
        p50(locked, "sample_to_read_ns") < 500_000,
        "locked reads a sample within half a period (p50 {} ns; clock {} ns)",
        p50(locked, "sample_to_read_ns"),
        p50(clock, "sample_to_read_ns")
    );
}
