//! The bridge is a bystander: killing it (SIGKILL, no cleanup, with a
//! remote watcher and a Foxglove client attached) changes nothing for the
//! loop — ticks keep increasing, no deadline is missed that was not missed
//! before, commands keep reaching the plant, and local control still works.

mod common;

use common::{free_port, lockstep_rig, remote, Bridge};
use serde_json::Value;
use std::process::{Command, Stdio};
use std::time::Duration;
use tests::JointWatcher;

fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn killing_the_bridge_changes_nothing_for_the_loop() {
    let mut rig = lockstep_rig("br-kill");
    let fox = free_port();
    let mut bridge = Bridge::start(
        &rig,
        &["--allow-control", "--foxglove", &format!("127.0.0.1:{fox}")],
    );
    // A busy bridge: a remote watcher pulling telemetry through it.
    let mut watcher = Command::new(tests::bin("servoctl"))
        .args([
            "--namespace",
            &rig.ns,
            "--remote",
            &bridge.endpoint,
            "watch",
            "--json",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("remote watch");
    let out = remote(&rig, &bridge.endpoint, &["gain", "0.6"]);
    assert!(out.status.success(), "the bridge steers before it dies");
    let joints = JointWatcher::start(&rig.ns);
    std::thread::sleep(Duration::from_millis(500));

    let before = rig.servoctl_json(&["status"]);
    let seq_before = joints.latest().expect("joint samples").seq;
    bridge.proc.signal(libc::SIGKILL);
    assert!(
        bridge.proc.wait_exit(Duration::from_secs(5)).is_some(),
        "the bridge is gone"
    );
    let _ = watcher.kill();
    let _ = watcher.wait();
    std::thread::sleep(Duration::from_millis(500));
    let mid = rig.servoctl_json(&["status"]);
    std::thread::sleep(Duration::from_millis(500));
    let after = rig.servoctl_json(&["status"]);

    assert!(
        u(&before, "ticks") < u(&mid, "ticks") && u(&mid, "ticks") < u(&after, "ticks"),
        "ticks keep increasing: {} → {} → {}",
        u(&before, "ticks"),
        u(&mid, "ticks"),
        u(&after, "ticks")
    );
    assert_eq!(
        u(&after, "missed_deadlines"),
        u(&before, "missed_deadlines"),
        "no deadline missed because the bridge died"
    );
    assert_eq!(after["fault_bits"], 0, "no fault: {after}");
    let seq_after = joints.latest().expect("joint samples").seq;
    assert!(
        seq_after > seq_before + 100,
        "the lockstep plant keeps stepping, i.e. commands keep flowing: seq {seq_before} → {seq_after}"
    );
    assert_eq!(
        after["lambda_per_s"], 0.6,
        "the gain set through the bridge stays: {after}"
    );
    let ack = rig.servoctl_json(&["switch", "hold"]);
    assert_eq!(ack["ok"], true, "local control still answered: {ack}");
    let daemon = rig.daemon.as_mut().expect("daemon");
    assert!(
        matches!(daemon.child.try_wait(), Ok(None)),
        "servod is still running"
    );
}
