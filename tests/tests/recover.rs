//! A recording of a servod killed with SIGKILL, as after a crash or a power
//! cut: `servod replay` refuses it with a pointer to `servod recover`, the
//! recovered file replays bit for bit and loses at most the last second,
//! and a third-party reader (the Python `mcap` package, pinned in
//! requirements-test.txt) reads it, indexed, with viewer-readable schemas.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use tests::{bin, Rig};

fn recording(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servod-recover-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    let _ = std::fs::remove_file(&path);
    path
}

fn servod(args: &[&str], files: &[&Path]) -> Output {
    Command::new(bin("servod"))
        .args(args)
        .args(files)
        .output()
        .expect("run servod")
}

fn json(out: &Output, what: &str) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{what} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// Reads `path` with the Python `mcap` package: per topic the message
/// count, schema name / encoding / text, the first log time, and whether
/// the file has a summary (index).
const READER: &str = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    topics = {}
    first_log = None
    for schema, channel, message in reader.iter_messages():
        t = topics.setdefault(channel.topic, {
            "count": 0, "schema_name": schema.name, "schema_encoding": schema.encoding,
            "message_encoding": channel.message_encoding,
            "schema": schema.data.decode() if schema.encoding == "jsonschema" else ""})
        t["count"] += 1
        if channel.message_encoding == "json":
            json.loads(message.data)
        first_log = message.log_time if first_log is None else min(first_log, message.log_time)
    print(json.dumps({"indexed": summary is not None and len(summary.chunk_indexes) > 0,
                      "first_log_time": first_log, "topics": topics}))
"#;

#[test]
fn a_sigkilled_recording_is_recovered_replays_bit_for_bit_and_reads_in_python_mcap() {
    let killed = recording("killed.mcap");
    let recovered = recording("recovered.mcap");
    let mut rig = Rig::new("rec-kill");
    rig.start_plant(&[]);
    rig.start_daemon(&[
        "--scheme",
        "classic",
        "--record",
        killed.to_str().expect("utf-8"),
    ]);
    rig.wait_ready(Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(2500));
    let before = rig.servoctl_json(&["status"]);
    let ticks_before = before["ticks"].as_u64().expect("ticks");
    let asked = Instant::now();
    let daemon = rig.daemon.as_mut().expect("daemon");
    daemon.signal(libc::SIGKILL);
    let status = daemon.wait_exit(Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.code().is_none()),
        "servod died of the signal: {status:?}"
    );
    assert!(
        asked.elapsed() < Duration::from_secs(1),
        "killed right after the status"
    );

    let refused = servod(&["replay"], &[&killed]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(
        refused.status.code(),
        Some(1),
        "an unfinished file is refused: {err}"
    );
    assert!(
        err.contains("servod recover"),
        "the error says how to recover it: {err}"
    );

    let out = servod(&["recover", "--json"], &[&killed, &recovered]);
    let r = json(&out, "servod recover");
    assert_eq!(out.status.code(), Some(0), "recovered: {r}");
    let ticks = r["ticks"].as_u64().expect("ticks");
    assert!(
        ticks + 1000 >= ticks_before,
        "at most the last second lost: {ticks} ticks kept, {ticks_before} run before the kill"
    );

    let out = servod(&["replay", "--json"], &[&recovered]);
    let report = json(&out, "servod replay");
    assert_eq!(
        out.status.code(),
        Some(0),
        "the recovered file replays: {report}"
    );
    assert_eq!(report["matched"], true, "bit for bit: {report}");
    assert_eq!(report["ticks"], ticks, "every kept tick: {report}");

    let python = tests::python::venv();
    let out = Command::new(&python)
        .args(["-c", READER])
        .arg(&recovered)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "python mcap reads the recovered file: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = json(&out, "the python reader");
    assert_eq!(
        read["indexed"], true,
        "the recovered file is indexed: {read}"
    );
    let wall_2020_ns = 1_577_836_800_000_000_000u64;
    assert!(
        read["first_log_time"]
            .as_u64()
            .is_some_and(|t| t > wall_2020_ns),
        "log time is wall clock: {}",
        read["first_log_time"]
    );
    let topics = read["topics"].as_object().expect("topics");
    assert_eq!(
        topics["/servod/raw/tick"]["count"], ticks,
        "every tick stamp"
    );
    for spec in servod_schemas::all_specs() {
        let t = topics
            .get(spec.topic)
            .unwrap_or_else(|| panic!("{}: recorded", spec.topic));
        assert_eq!(t["schema_name"], spec.schema_name, "{}", spec.topic);
        assert_eq!(t["message_encoding"], "json", "{}", spec.topic);
        let schema: Value =
            serde_json::from_str(t["schema"].as_str().expect("schema text")).expect("schema JSON");
        servod_schemas::rules::check(&schema)
            .unwrap_or_else(|e| panic!("{}: the viewer parser refuses it: {e}", spec.topic));
    }
    let _ = std::fs::remove_file(&killed);
    let _ = std::fs::remove_file(&recovered);
}
