//! Record and replay, in process (no iceoryx2): a plant and a controller
//! driven like the real-time loop (wall-clock `now_ns` with jitter, a
//! sample dropout that trips the staleness check, requests between ticks),
//! recorded through the same `Recorder` the loop uses, then checked with the
//! real `servod replay` binary: exact replay, tampering, truncation, garbage.

use daemon::controller::{Controller, ControllerConfig};
use daemon::record::{self, header::Param, raw, Header};
use servo::task::TaskConfig;
use shm_types::{
    ControlRequest, ControlResponse, FixedText, JointState, JointVelocityCommand, RequestCode,
    SensorSample,
};
use sim_plant::{Plant, PlantConfig, Stamp};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const TICKS: u64 = 2500;
const TAMPERED_TICK: u64 = 1234;

fn temp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servod-replay-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// Removes a test's files once it passed (a failure keeps them to look at).
fn cleanup(paths: &[&Path]) {
    for p in paths {
        let _ = std::fs::remove_file(p);
    }
}

fn request(code: RequestCode, name: &str, value: f64) -> ControlRequest {
    ControlRequest {
        name: FixedText::new(name),
        value,
        ..ControlRequest::new(code)
    }
}

/// The requests a client sends, by the tick after which they arrive.
fn requests_after(k: u64) -> Option<ControlRequest> {
    match k {
        300 => Some(request(RequestCode::SetGain, "", 0.7)),
        900 => Some(request(RequestCode::Switch, "hold", 0.0)),
        1000 => Some(request(RequestCode::Switch, "classic", 0.0)),
        _ => None,
    }
}

/// Runs the scenario into `path`; returns the fault ticks it went through.
fn record_run(path: &Path, lockstep: bool) -> u64 {
    let config = ControllerConfig {
        lockstep,
        initial_scheme: "classic".into(),
        ..ControllerConfig::default()
    };
    let params = vec![Param::from_config(
        "classic",
        "lambda",
        &daemon::config::ParamValue::Number(1.5),
    )];
    let header = Header::new(config.clone(), TaskConfig::default(), params.clone());
    let mut ctl = Controller::new(config, TaskConfig::default()).expect("controller");
    for p in &params {
        let v = p.to_config().expect("value");
        ctl.apply_param(&p.scheme, &p.name, &v).expect("parameter");
    }
    let (mut rec, writer) = record::start(path, &header).expect("start recording");
    let mut plant = Plant::new(PlantConfig::default()).expect("plant");
    plant.set_lockstep(lockstep);
    let (mut joint, mut sensor): (Option<JointState>, Option<SensorSample>) = (None, None);
    let mut resp = ControlResponse::default();
    for k in 0..TICKS {
        // Wall-clock-like time: 1 ms grid plus up to 0.3 ms of wake jitter.
        let now = 5_000_000_000 + k * 1_000_000 + (k * 7919) % 300_000;
        // A 30 ms sample dropout: the samples go stale after 20 ms.
        if lockstep || !(1500..1530).contains(&k) {
            let out = plant.sample(Stamp {
                seq: k + 1,
                stamp_ns: now - 150_000,
            });
            (joint, sensor) = (out.joint, out.sensor);
        }
        let cmd = *ctl.step(now, joint.as_ref(), sensor.as_ref());
        if let Some(req) = requests_after(k) {
            rec.request(ctl.tick_index(), now, &req);
            ctl.handle(&req, &mut resp);
            assert_eq!(resp.code, 0, "request accepted: {}", resp.message);
        }
        ctl.record_timing(20_000, 30_000, 1000, false);
        rec.tick(now, joint.as_ref(), sensor.as_ref(), &ctl);
        plant.step(Some(&cmd), 1e-3);
        // Give the writer time now and then: this loop runs far above 1 kHz
        // and the writer encodes every viewer topic of every tick.
        if k % 64 == 0 {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }
    drop(rec);
    let summary = writer.finish().expect("finish recording");
    assert_eq!(summary.dropped, 0, "no record dropped: {summary:?}");
    assert_eq!(summary.ticks, TICKS, "every tick written: {summary:?}");
    ctl.counters.fault_ticks
}

fn replay(path: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servod"))
        .args(["replay", "--json"])
        .arg(path)
        .output()
        .expect("run servod replay")
}

fn report(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "no JSON report ({e}): {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// Copies a recording message by message, letting `edit` change any payload.
fn rewrite(src: &Path, dst: &Path, mut edit: impl FnMut(&str, &mut Vec<u8>)) {
    let bytes = std::fs::read(src).expect("read recording");
    let file = std::fs::File::create(dst).expect("create copy");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).expect("writer");
    let metadata: Vec<mcap::records::Metadata> = mcap::read::LinearReader::new(&bytes)
        .expect("reader")
        .filter_map(|r| match r.expect("record") {
            mcap::records::Record::Metadata(m) => Some(m),
            _ => None,
        })
        .collect();
    w.write_metadata(&metadata[0]).expect("header");
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let mut m = m.expect("message");
        let mut data = m.data.to_vec();
        edit(&m.channel.topic, &mut data);
        m.data = data.into();
        w.write(&m).expect("write message");
    }
    for m in &metadata[1..] {
        w.write_metadata(m).expect("summary");
    }
    w.finish().expect("finish copy");
}

#[test]
fn a_run_recorded_in_real_time_mode_replays_bit_exactly() {
    let path = temp_path("realtime.mcap");
    let fault_ticks = record_run(&path, false);
    assert!(
        fault_ticks > 0,
        "the dropout must trip the staleness check (uses now_ns)"
    );
    let out = replay(&path);
    let r = report(&out);
    assert_eq!(out.status.code(), Some(0), "exit 0 on a match: {r}");
    assert_eq!(r["matched"], true, "every command matches: {r}");
    assert_eq!(r["ticks"], TICKS, "every tick replayed: {r}");
    assert_eq!(r["commands_compared"], TICKS, "every command compared: {r}");
    assert_eq!(r["requests_applied"], 3, "the three requests applied: {r}");
    assert_eq!(r["mode"], "realtime", "mode from the header: {r}");
    cleanup(&[&path]);
}

#[test]
fn a_tampered_command_is_detected_at_its_tick() {
    let path = temp_path("to-tamper.mcap");
    record_run(&path, false);
    let copy = temp_path("tampered.mcap");
    let mut flipped = 0;
    rewrite(&path, &copy, |topic, data| {
        if topic != record::topic::COMMAND {
            return;
        }
        let mut c: JointVelocityCommand = raw::decode(data).expect("command bytes");
        if c.tick == TAMPERED_TICK {
            c.dq[2] = f64::from_bits(c.dq[2].to_bits() ^ 1);
            raw::encode(&c, data);
            flipped += 1;
        }
    });
    assert_eq!(flipped, 1, "exactly one command tampered");
    let out = replay(&copy);
    let r = report(&out);
    assert_eq!(out.status.code(), Some(3), "exit 3 on a mismatch: {r}");
    assert_eq!(r["matched"], false, "mismatch reported: {r}");
    assert_eq!(
        r["first_mismatch"]["tick"], TAMPERED_TICK,
        "first mismatching tick: {r}"
    );
    assert_eq!(r["first_mismatch"]["field"], "dq[2]", "the field: {r}");
    assert_eq!(
        r["mismatched_commands"], 1,
        "only that command differs: {r}"
    );
    let human = Command::new(env!("CARGO_BIN_EXE_servod"))
        .arg("replay")
        .arg(&copy)
        .output()
        .expect("run servod replay");
    let text = String::from_utf8_lossy(&human.stdout);
    assert!(
        text.contains(&format!("first at tick {TAMPERED_TICK}")) && text.contains("dq[2]"),
        "the human report names the tick and field: {text}"
    );
    cleanup(&[&path, &copy]);
}

#[test]
fn a_tampered_sample_changes_the_replayed_commands() {
    let path = temp_path("sample-source.mcap");
    record_run(&path, false);
    let copy = temp_path("sample-tampered.mcap");
    let mut seen = 0;
    rewrite(&path, &copy, |topic, data| {
        if topic == record::topic::JOINT {
            seen += 1;
            if seen == 700 {
                let mut j: JointState = raw::decode(data).expect("joint bytes");
                j.q[0] += 1e-6;
                raw::encode(&j, data);
            }
        }
    });
    let out = replay(&copy);
    let r = report(&out);
    assert_eq!(
        out.status.code(),
        Some(3),
        "replay uses the recorded samples: {r}"
    );
    cleanup(&[&path, &copy]);
}

#[test]
fn truncated_and_garbage_files_get_a_clear_error_and_exit_1_without_panicking() {
    let path = temp_path("to-truncate.mcap");
    record_run(&path, false);
    let bytes = std::fs::read(&path).expect("read");
    let mut cases: Vec<(String, Vec<u8>, &[&str])> = [10, bytes.len() / 2, bytes.len() - 1]
        .into_iter()
        .map(|n| {
            (
                format!("cut at {n}"),
                bytes[..n].to_vec(),
                &["truncated"][..],
            )
        })
        .collect();
    let garbage: Vec<u8> = (0..100_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    cases.push(("garbage".into(), garbage.clone(), &["not an MCAP file"]));
    cases.push((
        "empty".into(),
        Vec::new(),
        &["truncated", "not an MCAP file"],
    ));
    let mut magic_then_garbage = bytes[..8].to_vec();
    magic_then_garbage.extend_from_slice(&garbage);
    cases.push((
        "magic + garbage".into(),
        magic_then_garbage,
        &["corrupt", "truncated"],
    ));
    for (label, data, expect) in cases {
        let file = temp_path(&format!("bad-{}.mcap", label.replace(' ', "-")));
        std::fs::write(&file, &data).expect("write");
        let out = replay(&file);
        cleanup(&[&file]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{label}: exit 1: {err}");
        assert!(!err.contains("panicked"), "{label}: no panic: {err}");
        assert!(
            expect.iter().any(|e| err.contains(e)) && err.contains("servod: error:"),
            "{label}: a clear error containing {expect:?}: {err}"
        );
    }
    let missing = replay(&temp_path("no-such-file.mcap"));
    assert_eq!(missing.status.code(), Some(1), "a missing file: exit 1");
    // One flipped bit anywhere: the CRCs catch it, nothing panics.
    let flipped = temp_path("bit-flip.mcap");
    for i in 0..40u64 {
        let pos = (i * 7919 * 104_729 % bytes.len() as u64) as usize;
        let mut data = bytes.clone();
        data[pos] ^= 1 << (i % 8);
        std::fs::write(&flipped, &data).expect("write");
        let out = replay(&flipped);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "flip at {pos}: no panic: {err}");
        assert!(
            matches!(out.status.code(), Some(1 | 3)),
            "flip at {pos}: detected (exit 1 or 3), got {:?}: {err}",
            out.status.code()
        );
    }
    cleanup(&[&path, &flipped]);
}

#[test]
fn two_in_process_lockstep_runs_record_bit_identical_command_streams() {
    let (a, b) = (temp_path("lockstep-a.mcap"), temp_path("lockstep-b.mcap"));
    record_run(&a, true);
    record_run(&b, true);
    let ca = record::replay::read_commands(&a).expect("read a");
    let cb = record::replay::read_commands(&b).expect("read b");
    assert_eq!(ca.len() as u64, TICKS, "every command recorded");
    let bytes = |c: &JointVelocityCommand| {
        let mut v = Vec::new();
        raw::encode(c, &mut v);
        v
    };
    for (x, y) in ca.iter().zip(&cb) {
        assert_eq!(bytes(x), bytes(y), "tick {}: commands differ", x.tick);
    }
    assert!(
        ca.iter().any(|c| c.dq.iter().any(|v| *v != 0.0)),
        "the run moved the arm (commands are not all zero)"
    );
    let out = replay(&a);
    assert_eq!(
        out.status.code(),
        Some(0),
        "a lockstep run replays: {}",
        report(&out)
    );
}

/// Every channel of `bytes` with its schema (name, encoding, data).
fn channels(bytes: &[u8]) -> Vec<(String, String, String, Vec<u8>, String)> {
    let summary = mcap::Summary::read(bytes)
        .expect("summary")
        .expect("an indexed file");
    summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("every channel has a schema");
            (
                c.topic.clone(),
                s.name.clone(),
                s.encoding.clone(),
                s.data.to_vec(),
                c.message_encoding.clone(),
            )
        })
        .collect()
}

#[test]
fn every_recorded_viewer_schema_passes_the_foxglove_parser_rules_and_log_time_is_wall_clock() {
    let path = temp_path("viewer.mcap");
    record_run(&path, false);
    let bytes = std::fs::read(&path).expect("read");
    let mut json_topics = std::collections::BTreeSet::new();
    for (topic, name, encoding, data, message_encoding) in channels(&bytes) {
        if encoding == "jsonschema" {
            let schema: serde_json::Value = serde_json::from_slice(&data).expect("schema JSON");
            servod_schemas::rules::check(&schema)
                .unwrap_or_else(|e| panic!("{topic} ({name}): {e}"));
            assert_eq!(message_encoding, "json", "{topic}: JSON messages");
            json_topics.insert(topic);
        } else {
            assert!(encoding.starts_with("servod-raw/"), "{topic}: raw bytes");
            assert!(
                topic.starts_with("/servod/raw/"),
                "{topic}: under /servod/raw"
            );
        }
    }
    let shared: std::collections::BTreeSet<String> = servod_schemas::all_specs()
        .iter()
        .map(|s| s.topic.to_string())
        .collect();
    assert_eq!(
        json_topics, shared,
        "the live view's topics, one schema each"
    );
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    let year_2020_ns = 1_577_836_800_000_000_000u64;
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        assert!(
            m.log_time > year_2020_ns,
            "{}: log time {} is wall clock",
            m.channel.topic,
            m.log_time
        );
        if m.channel.message_encoding == "json" {
            let _: serde_json::Value = serde_json::from_slice(&m.data)
                .unwrap_or_else(|e| panic!("{}: JSON message: {e}", m.channel.topic));
        }
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
    }
    assert_eq!(counts["/servod/telemetry"], TICKS, "telemetry per tick");
    assert_eq!(counts["/servod/command"], TICKS, "decoded command per tick");
    assert!(
        counts["/servod/joint_state"] > TICKS / 2,
        "decoded joint samples"
    );
    assert!(
        counts["/servod/sensor"] > TICKS / 2,
        "decoded sensor samples"
    );
    assert!(
        (70..=90).contains(&counts["/servod/tf"]),
        "3D at 30 Hz of loop time: {} in 2.5 s",
        counts["/servod/tf"]
    );
    cleanup(&[&path]);
}

fn recover(input: &Path, output: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servod"))
        .args(["recover", "--json"])
        .arg(input)
        .arg(output)
        .output()
        .expect("run servod recover")
}

#[test]
fn a_recording_cut_anywhere_is_recovered_into_one_that_replays_its_complete_ticks() {
    let path = temp_path("to-recover.mcap");
    record_run(&path, false);
    let bytes = std::fs::read(&path).expect("read");
    let out_path = temp_path("recovered.mcap");
    let mut last_ticks = 0;
    for fraction in [0.3, 0.6, 0.97] {
        let cut = temp_path("cut.mcap");
        std::fs::write(&cut, &bytes[..(bytes.len() as f64 * fraction) as usize]).expect("write");
        let out = recover(&cut, &out_path);
        let r = report(&out);
        assert_eq!(
            out.status.code(),
            Some(0),
            "cut at {fraction}: recovered: {r}"
        );
        let ticks = r["ticks"].as_u64().expect("ticks");
        assert!(ticks > last_ticks, "a longer file keeps more ticks: {r}");
        last_ticks = ticks;
        let replayed = replay(&out_path);
        let rr = report(&replayed);
        assert_eq!(
            replayed.status.code(),
            Some(0),
            "cut at {fraction}: replays: {rr}"
        );
        assert_eq!(rr["ticks"], ticks, "every kept tick replayed");
        assert_eq!(rr["matched"], true, "bit for bit");
        cleanup(&[&cut]);
    }
    let out = recover(&path, &out_path);
    assert_eq!(
        report(&out)["ticks"],
        TICKS,
        "a finished file keeps every tick"
    );
    let out = recover(&temp_path("no-such.mcap"), &out_path);
    assert_eq!(out.status.code(), Some(1), "a missing file: exit 1");
    cleanup(&[&path, &out_path]);
}
