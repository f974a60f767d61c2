//! The Python client side (`servod.Client`) against the real servod: status,
//! switch, set (and a refused set), watch — each checked against what
//! `servoctl` reports for the same daemon.

use serde_json::Value;
use std::time::Duration;
use tests::Rig;

const SCRIPT: &str = r#"
import json, sys
from servod import Client, Refused
c = Client(sys.argv[1])
before = c.status()
c.switch("classic")
c.set("classic.lambda", 0.7)
try:
    c.set("classic.no_such_parameter", 1.0)
    refused = None
except Refused as e:
    refused = e.message
after = c.status()
records = list(c.watch(count=5, duration_s=5.0))
params = c.params("classic")
print(json.dumps({
    "before_ticks": before["ticks"],
    "after_scheme": after["scheme"],
    "after_lambda": after["lambda"],
    "after_fault": after["fault"],
    "pid": after["pid"],
    "refused": refused,
    "watched": len(records),
    "watched_schemes": sorted({r["scheme"] for r in records}),
    "dq_len": len(records[0]["dq"]) if records else 0,
    "lambda_param": [p["value"] for p in params if p["name"] == "classic.lambda"],
}))
"#;

#[test]
fn a_python_client_reads_status_switches_sets_and_watches_a_running_servod() {
    let mut rig = Rig::new("py-client");
    rig.start_plant(&[]).start_daemon(&[]);
    rig.wait_ready(Duration::from_secs(15));
    let out = tests::python::run_code(SCRIPT, &[&rig.ns]);
    let got: Value = serde_json::from_str(out.trim())
        .unwrap_or_else(|e| panic!("the Python client printed no JSON ({e}): {out}"));
    let status = rig.servoctl_json(&["status"]);
    assert!(
        got["before_ticks"].as_u64().unwrap_or(0) > 0,
        "status from Python shows a ticking loop: {got}"
    );
    assert_eq!(
        got["after_scheme"], "classic",
        "switch from Python took effect: {got}"
    );
    assert_eq!(
        status["scheme"], "classic",
        "servoctl sees the scheme Python chose"
    );
    assert_eq!(
        got["after_lambda"], 0.7,
        "set from Python took effect: {got}"
    );
    assert_eq!(
        got["lambda_param"],
        serde_json::json!([0.7]),
        "params from Python list the new value"
    );
    let refused = got["refused"].as_str().unwrap_or("");
    assert!(
        refused.contains("no_such_parameter"),
        "an unknown parameter is refused with servod's message, got {refused:?}"
    );
    assert_eq!(
        got["pid"], status["pid"],
        "both clients reach the same servod"
    );
    assert_eq!(
        got["watched"], 5,
        "watch yields the records asked for: {got}"
    );
    assert_eq!(got["watched_schemes"], serde_json::json!(["classic"]));
    assert_eq!(
        got["dq_len"].as_u64(),
        Some(shm_types::MAX_JOINTS as u64),
        "dq arrives as a MAX_JOINTS array"
    );
}
