//! Helpers for the multi-process tests: start the real binaries on a unique
//! namespace, talk to them through `servoctl`, watch the plant's joint
//! stream, and clean up in `Drop` even when a test fails.
//!
//! The binaries are looked up beside the test executable
//! (`target/<profile>/`); `cargo test --workspace` builds them first.

use serde_json::Value;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Path of a workspace binary built in the same profile as the tests.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} not found: build the workspace first (`cargo test --workspace` does)",
        path.display()
    );
    path
}

/// A namespace no other test (or rig on this machine) uses.
pub fn unique_namespace(label: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("t-{label}-{}-{k}-{nanos}", std::process::id())
}

/// A child process killed (SIGKILL) and reaped when dropped.
pub struct Proc {
    pub child: Child,
    pub name: String,
}

impl Proc {
    pub fn spawn(name: &str, args: &[String]) -> Self {
        let child = Command::new(bin(name))
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        Self {
            child,
            name: name.into(),
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    pub fn signal(&self, sig: i32) {
        // SAFETY: sending a signal to our own child.
        unsafe { libc::kill(self.pid(), sig) };
    }

    /// Waits for the exit status, up to `timeout`.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        None
    }

    /// Everything the process wrote to stderr (after it exited).
    pub fn stderr(&mut self) -> String {
        use std::io::Read;
        let mut s = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut s);
        }
        s
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// One test rig: a plant, a daemon and the namespace they share.
pub struct Rig {
    pub ns: String,
    pub plant: Option<Proc>,
    pub daemon: Option<Proc>,
}

impl Rig {
    pub fn new(label: &str) -> Self {
        Self {
            ns: unique_namespace(label),
            plant: None,
            daemon: None,
        }
    }

    fn with_ns(&self, extra: &[&str]) -> Vec<String> {
        let mut v = vec!["--namespace".to_string(), self.ns.clone()];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    }

    pub fn start_plant(&mut self, extra: &[&str]) -> &mut Self {
        self.plant = Some(Proc::spawn("viper-sim", &self.with_ns(extra)));
        self
    }

    pub fn start_daemon(&mut self, extra: &[&str]) -> &mut Self {
        self.daemon = Some(Proc::spawn("servod", &self.with_ns(extra)));
        self
    }

    /// Runs `servoctl --namespace <ns> args…` to completion.
    pub fn servoctl(&self, args: &[&str]) -> Output {
        let mut full = self.with_ns(&[]);
        full.extend(args.iter().map(|s| s.to_string()));
        Command::new(bin("servoctl"))
            .args(&full)
            .output()
            .expect("run servoctl")
    }

    /// Runs a servoctl command with `--json`, asserting success, and parses it.
    pub fn servoctl_json(&self, args: &[&str]) -> Value {
        let mut a = args.to_vec();
        a.push("--json");
        let out = self.servoctl(&a);
        assert!(
            out.status.success(),
            "servoctl {args:?} failed: {}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        serde_json::from_str(&text)
            .unwrap_or_else(|e| panic!("servoctl {args:?} printed no JSON ({e}): {text}"))
    }

    /// Polls `servoctl status --json` until it answers.
    pub fn wait_ready(&self, timeout: Duration) -> Value {
        let start = Instant::now();
        loop {
            let out = self.servoctl(&["status", "--json"]);
            if out.status.success() {
                if let Ok(v) = serde_json::from_slice::<Value>(&out.stdout) {
                    return v;
                }
            }
            assert!(
                start.elapsed() < timeout,
                "servod on {} did not answer within {timeout:?}: {}",
                self.ns,
                String::from_utf8_lossy(&out.stderr)
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Polls status until `pred` holds; returns the status that satisfied it.
    pub fn wait_status(
        &self,
        timeout: Duration,
        what: &str,
        pred: impl Fn(&Value) -> bool,
    ) -> Value {
        let start = Instant::now();
        let mut last = Value::Null;
        while start.elapsed() < timeout {
            let out = self.servoctl(&["status", "--json"]);
            if let Ok(v) = serde_json::from_slice::<Value>(&out.stdout) {
                if pred(&v) {
                    return v;
                }
                last = v;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("{what}: not reached within {timeout:?}; last status {last}");
    }
}

/// One joint sample as the test saw it.
#[derive(Debug, Clone, Copy)]
pub struct SeenJoint {
    /// When the test received it (monotonic, since the watcher started).
    pub at: Duration,
    pub seq: u64,
    pub stamp_ns: u64,
    pub q: [f64; 6],
    pub dq: [f64; 6],
    pub plant_flags: u32,
    pub limit_flags: [u8; 6],
}

/// Subscribes to `<ns>/joint_state` on its own thread and keeps every sample.
pub struct JointWatcher {
    pub samples: Arc<Mutex<Vec<SeenJoint>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl JointWatcher {
    pub fn start(ns: &str) -> Self {
        use iceoryx2::prelude::*;
        let samples = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (s2, st2) = (samples.clone(), stop.clone());
        let name = shm_types::ServiceNames::new(ns)
            .expect("namespace")
            .joint_state;
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            set_log_level_from_env_or(LogLevel::Error);
            let node = NodeBuilder::new().create::<ipc::Service>().expect("node");
            let service_name: ServiceName = name.as_str().try_into().expect("name");
            let start = Instant::now();
            let sub = loop {
                let opened = node
                    .service_builder(&service_name)
                    .publish_subscribe::<shm_types::JointState>()
                    .open()
                    .ok()
                    .and_then(|s| s.subscriber_builder().create().ok());
                if let Some(sub) = opened {
                    break sub;
                }
                assert!(
                    start.elapsed() < Duration::from_secs(20),
                    "joint_state never appeared"
                );
                std::thread::sleep(Duration::from_millis(20));
            };
            let _ = ready_tx.send(());
            while !st2.load(Ordering::Relaxed) {
                while let Ok(Some(s)) = sub.receive() {
                    let j = *s.payload();
                    s2.lock().expect("lock").push(SeenJoint {
                        at: start.elapsed(),
                        seq: j.seq,
                        stamp_ns: j.stamp_ns,
                        q: j.q,
                        dq: j.dq,
                        plant_flags: j.plant_flags,
                        limit_flags: j.limit_flags,
                    });
                }
                std::thread::sleep(Duration::from_micros(200));
            }
        });
        let _ = ready_rx.recv_timeout(Duration::from_secs(20));
        Self {
            samples,
            stop,
            thread: Some(thread),
        }
    }

    pub fn snapshot(&self) -> Vec<SeenJoint> {
        self.samples.lock().expect("lock").clone()
    }

    pub fn latest(&self) -> Option<SeenJoint> {
        self.samples.lock().expect("lock").last().copied()
    }
}

impl Drop for JointWatcher {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// ‖v‖∞.
pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Monotonic clock now, ns (the same clock the processes stamp with).
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid out-pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sends one request to the plant's `<ns>/plant_control` server and waits
/// for its answer (up to 5 s).
pub fn plant_request(ns: &str, req: shm_types::PlantRequest) -> shm_types::PlantResponse {
    use iceoryx2::prelude::*;
    set_log_level_from_env_or(LogLevel::Error);
    let name = shm_types::ServiceNames::new(ns)
        .expect("namespace")
        .plant_control;
    let node = NodeBuilder::new().create::<ipc::Service>().expect("node");
    let service_name: ServiceName = name.as_str().try_into().expect("name");
    let service = node
        .service_builder(&service_name)
        .request_response::<shm_types::PlantRequest, shm_types::PlantResponse>()
        .open()
        .expect("plant_control service (is viper-sim running?)");
    let client = service.client_builder().create().expect("client");
    let pending = client.send_copy(req).expect("send plant request");
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(5) {
        if let Ok(Some(r)) = pending.receive() {
            return *r.payload();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    panic!("viper-sim on {ns} did not answer a plant request within 5 s");
}

/// Asks the plant to inject a fault for `duration_s`.
pub fn inject_fault(ns: &str, fault: shm_types::PlantFault, duration_s: f64) {
    let req = shm_types::PlantRequest {
        code: shm_types::PlantRequestCode::InjectFault.code(),
        fault: fault.code(),
        duration_s,
        ..Default::default()
    };
    let r = plant_request(ns, req);
    assert_eq!(r.code, 0, "fault injection refused: {}", r.message);
}

/// Writes a file under a per-process temporary folder; returns its path.
pub fn temp_file(name: &str, contents: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servod-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write temp file");
    path
}
