//! Shared by the bridge's multi-process tests: a lockstep rig (the real
//! `viper-sim` and `servod` from `tests`), a `servod-bridge` listening on a
//! free loopback port, and `servoctl --remote` against it. Every test has
//! its own namespace and its own ports; everything is killed on drop.

#![allow(dead_code)] // each test file uses a part of it

use serde_json::Value;
use std::net::TcpListener;
use std::process::Output;
use std::time::{Duration, Instant};
use tests::{Proc, Rig};

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// A lockstep plant and daemon on a fresh namespace, answering.
pub fn lockstep_rig(label: &str) -> Rig {
    let mut rig = Rig::new(label);
    rig.start_plant(&["--lockstep"]);
    rig.start_daemon(&["--lockstep", "--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(30));
    rig
}

/// A running `servod-bridge` and the endpoint it listens on.
pub struct Bridge {
    pub proc: Proc,
    pub endpoint: String,
}

impl Bridge {
    /// Starts `servod-bridge --namespace <ns> --listen tcp/127.0.0.1:<free>
    /// --no-multicast-scouting extra…` and waits until it answers.
    pub fn start(rig: &Rig, extra: &[&str]) -> Self {
        let bridge = Self::spawn(rig, extra);
        bridge.wait_ready(rig, Duration::from_secs(30));
        bridge
    }

    /// Starts the bridge without waiting for it (nor for servod).
    pub fn spawn(rig: &Rig, extra: &[&str]) -> Self {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let mut args: Vec<String> = [
            "--namespace",
            &rig.ns,
            "--listen",
            &endpoint,
            "--no-multicast-scouting",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        args.extend(extra.iter().map(|s| s.to_string()));
        Self {
            proc: Proc::spawn("servod-bridge", &args),
            endpoint,
        }
    }

    /// Polls `servoctl --remote <endpoint> status --json` until it answers.
    pub fn wait_ready(&self, rig: &Rig, timeout: Duration) {
        let start = Instant::now();
        loop {
            let out = remote(rig, &self.endpoint, &["status", "--json"]);
            if out.status.success() {
                return;
            }
            assert!(
                start.elapsed() < timeout,
                "servod-bridge at {} did not answer within {timeout:?}: {}",
                self.endpoint,
                String::from_utf8_lossy(&out.stderr)
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// `servoctl --namespace <ns> --remote <endpoint> args…`.
pub fn remote(rig: &Rig, endpoint: &str, args: &[&str]) -> Output {
    let mut full = vec!["--remote", endpoint];
    full.extend_from_slice(args);
    rig.servoctl(&full)
}

/// `remote` with `--json`, asserting success; the parsed JSON.
pub fn remote_json(rig: &Rig, endpoint: &str, args: &[&str]) -> Value {
    let mut a = args.to_vec();
    a.push("--json");
    let out = remote(rig, endpoint, &a);
    assert!(
        out.status.success(),
        "servoctl --remote {args:?} failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "servoctl --remote {args:?} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// The JSON lines of a `watch --json` output.
pub fn json_lines(out: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

/// Writes `contents` to a fresh file; returns its path as a string.
pub fn token_file(name: &str, contents: &str) -> String {
    tests::temp_file(name, contents)
        .to_str()
        .expect("UTF-8 temp path")
        .to_string()
}
