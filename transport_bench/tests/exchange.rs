//! `transport-bench` end to end: short runs over the three transports and
//! both paces must answer every exchange and report ordered distributions
//! and the UDS / iceoryx2 and futex / iceoryx2 ratios.

use serde_json::Value;
use std::process::Command;

#[test]
fn every_transport_answers_every_exchange_and_reports_its_ratio() {
    let out = Command::new(env!("CARGO_BIN_EXE_transport-bench"))
        .args(["--duration-s", "0.5", "--json"])
        .output()
        .expect("transport-bench runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {stderr}", out.status);
    let r: Value = serde_json::from_slice(&out.stdout).expect("one JSON document");
    assert_eq!(r["schema"], "transport-bench/1", "schema tag");
    let runs = r["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 6, "3 transports × 2 paces: {runs:?}");
    for run in runs {
        let name = format!("{} {}", run["transport"], run["pace"]);
        let d = &run["round_trip_ns"];
        let q: Vec<u64> = ["p50_ns", "p90_ns", "p99_ns", "p99_9_ns", "max_ns"]
            .iter()
            .map(|k| {
                d[k].as_u64()
                    .unwrap_or_else(|| panic!("{name}: {k} missing"))
            })
            .collect();
        assert!(q.windows(2).all(|w| w[0] <= w[1]), "{name}: ordered {q:?}");
        assert!(q[0] > 0, "{name}: a round trip takes time");
        assert_eq!(run["lost"], 0, "{name}: nothing lost on an idle machine");
        let n = run["exchanges"].as_u64().expect("exchanges");
        if run["pace"] == "periodic_1khz" {
            assert!(
                (300..=520).contains(&n),
                "{name}: ≈ 500 exchanges in 0.5 s, got {n}"
            );
        } else {
            assert!(n > 500, "{name}: flood is faster than 1 kHz, got {n}");
        }
    }
    let ratios = r["ratios"].as_array().expect("ratios");
    assert_eq!(ratios.len(), 2, "one ratio per pace");
    for q in ratios {
        for k in [
            "uds_over_iceoryx2_p50",
            "uds_over_iceoryx2_p99",
            "uds_over_iceoryx2_max",
            "futex_over_iceoryx2_p50",
            "futex_over_iceoryx2_p99",
            "futex_over_iceoryx2_max",
        ] {
            assert!(q[k].as_f64().is_some_and(|x| x > 0.0), "{k} in {q}");
        }
    }
}

#[test]
fn a_zero_duration_is_refused_with_exit_code_two() {
    let out = Command::new(env!("CARGO_BIN_EXE_transport-bench"))
        .args(["--duration-s", "0"])
        .output()
        .expect("transport-bench runs");
    assert_eq!(out.status.code(), Some(2), "usage error");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--duration-s"),
        "the message names the flag"
    );
}
