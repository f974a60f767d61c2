//! Helpers for the multi-process tests: start the real binaries on a unique
//! namespace, talk to them through `servoctl`, watch the plant's joint
//! stream, and clean up in `Drop` even when a test fails.
//!
//! The binaries are looked up beside the test executable
//! (`target/<profile>/`); `cargo test --workspace` builds them first.

pub mod franka;
pub mod python;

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

impl Rig {
    /// Waits (up to `timeout`) for the rig's lockstep plant to end its
    /// simulated run with exit 0, then returns the first finite image error
    /// servod published on `telemetry` and its last telemetry record.
    pub fn finish_lockstep_run(
        &mut self,
        telemetry: &StreamWatcher<shm_types::Telemetry>,
        timeout: Duration,
    ) -> (f64, shm_types::Telemetry) {
        let plant = self.plant.as_mut().expect("a plant");
        let status = plant.wait_exit(timeout);
        let name = plant.name.clone();
        assert!(
            status.is_some_and(|s| s.success()),
            "{name} ends its simulated run within {timeout:?}: {}",
            plant.stderr()
        );
        std::thread::sleep(Duration::from_millis(200));
        let first = telemetry
            .snapshot()
            .iter()
            .map(|t| t.value.error_px)
            .find(|e| e.is_finite())
            .expect("servod published an image error");
        let last = telemetry.latest().expect("servod published telemetry");
        (first, last)
    }
}

/// One joint sample as the test saw it.
#[derive(Debug, Clone, Copy)]
pub struct SeenJoint {
    /// When the test received it (monotonic, since the watcher started).
    pub at: Duration,
    pub seq: u64,
    pub stamp_ns: u64,
    pub q: [f64; shm_types::MAX_JOINTS],
    pub dq: [f64; shm_types::MAX_JOINTS],
    pub plant_flags: u32,
    pub limit_flags: [u8; shm_types::MAX_JOINTS],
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
pub use realtime::clock::now_ns;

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
    inject_fault_answered(ns, fault, duration_s);
}

/// [`inject_fault`], returning the plant's answer: its `joint_state` is the
/// plant's state when it applied the fault (`seq`: the last sample it had
/// published, taken before the fault).
pub fn inject_fault_answered(
    ns: &str,
    fault: shm_types::PlantFault,
    duration_s: f64,
) -> shm_types::PlantResponse {
    let req = shm_types::PlantRequest {
        code: shm_types::PlantRequestCode::InjectFault.code(),
        fault: fault.code(),
        duration_s,
        ..Default::default()
    };
    let r = plant_request(ns, req);
    assert_eq!(r.code, 0, "fault injection refused: {}", r.message);
    r
}

/// Writes a file under a per-process temporary folder; returns its path.
pub fn temp_file(name: &str, contents: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servod-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write temp file");
    path
}

// ------------------------------------------------------------------ streams

/// A payload with a sequence number and a monotonic stamp.
pub trait Stamped {
    fn seq(&self) -> u64;
    fn stamp_ns(&self) -> u64;
}

impl Stamped for shm_types::JointVelocityCommand {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

impl Stamped for shm_types::Telemetry {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

impl Stamped for shm_types::SensorSample {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

impl Stamped for shm_types::JointState {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

/// One sample of a stream and when the test received it (`now_ns`).
#[derive(Debug, Clone, Copy)]
pub struct Seen<T> {
    pub received_ns: u64,
    pub value: T,
}

/// Subscribes to one publish-subscribe service of a namespace on its own
/// thread (polling every 100 µs) and keeps every sample it receives.
/// Samples lost to the subscriber buffer show as gaps in `seq` (`gaps`).
pub struct StreamWatcher<T: Copy + Send + 'static> {
    samples: Arc<Mutex<Vec<Seen<T>>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl<T> StreamWatcher<T>
where
    T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Copy + Send + Stamped + 'static,
{
    /// Watches the service `pick(names)` of namespace `ns`; returns once
    /// subscribed (the service may appear up to 20 s later).
    pub fn start(ns: &str, pick: fn(&shm_types::ServiceNames) -> &str) -> Self {
        use iceoryx2::prelude::*;
        let names = shm_types::ServiceNames::new(ns).expect("namespace");
        let name = pick(&names).to_string();
        let samples = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (s2, st2) = (samples.clone(), stop.clone());
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            set_log_level_from_env_or(LogLevel::Error);
            let node = NodeBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .expect("node");
            let service_name: ServiceName = name.as_str().try_into().expect("name");
            let start = Instant::now();
            let (_service, sub) = loop {
                let opened = node
                    .service_builder(&service_name)
                    .publish_subscribe::<T>()
                    .open()
                    .ok()
                    .and_then(|s| {
                        let max = s.static_config().subscriber_max_buffer_size();
                        let sub = s.subscriber_builder().buffer_size(max).create().ok()?;
                        Some((s, sub))
                    });
                if let Some(pair) = opened {
                    break pair;
                }
                if start.elapsed() > Duration::from_secs(20) || st2.load(Ordering::Relaxed) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(10));
            };
            let _ = ready_tx.send(());
            while !st2.load(Ordering::Relaxed) {
                while let Ok(Some(s)) = sub.receive() {
                    let seen = Seen {
                        received_ns: now_ns(),
                        value: *s.payload(),
                    };
                    s2.lock().expect("lock").push(seen);
                }
                std::thread::sleep(Duration::from_micros(100));
            }
        });
        let subscribed = ready_rx.recv_timeout(Duration::from_secs(20)).is_ok();
        assert!(
            subscribed,
            "service {} never appeared on {ns}",
            pick(&names)
        );
        Self {
            samples,
            stop,
            thread: Some(thread),
        }
    }

    /// Every sample so far.
    pub fn snapshot(&self) -> Vec<Seen<T>> {
        self.samples.lock().expect("lock").clone()
    }

    /// The values received after `since_ns` (test clock).
    pub fn since(&self, since_ns: u64) -> Vec<T> {
        self.samples
            .lock()
            .expect("lock")
            .iter()
            .filter(|s| s.received_ns >= since_ns)
            .map(|s| s.value)
            .collect()
    }

    pub fn latest(&self) -> Option<T> {
        self.samples.lock().expect("lock").last().map(|s| s.value)
    }

    /// Waits until a sample received after `since_ns` satisfies `pred`.
    pub fn wait_for(
        &self,
        since_ns: u64,
        timeout: Duration,
        what: &str,
        pred: impl Fn(&T) -> bool,
    ) -> T {
        let start = Instant::now();
        loop {
            if let Some(v) = self
                .samples
                .lock()
                .expect("lock")
                .iter()
                .find(|s| s.received_ns >= since_ns && pred(&s.value))
            {
                return v.value;
            }
            assert!(
                start.elapsed() < timeout,
                "{what}: not seen within {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Samples missed between consecutive received ones (gaps in `seq`).
    pub fn gaps(&self) -> u64 {
        let v = self.samples.lock().expect("lock");
        v.windows(2)
            .map(|w| {
                let (a, b) = (w[0].value.seq(), w[1].value.seq());
                b.saturating_sub(a).saturating_sub(1)
            })
            .sum()
    }
}

impl<T: Copy + Send + 'static> Drop for StreamWatcher<T> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Watches the daemon's commands (`<ns>/joint_velocity`).
pub fn watch_commands(ns: &str) -> StreamWatcher<shm_types::JointVelocityCommand> {
    StreamWatcher::start(ns, |n| &n.joint_velocity)
}

/// Watches the daemon's telemetry (`<ns>/telemetry`).
pub fn watch_telemetry(ns: &str) -> StreamWatcher<shm_types::Telemetry> {
    StreamWatcher::start(ns, |n| &n.telemetry)
}

/// Watches the plant's sensor samples (`<ns>/sensor`).
pub fn watch_sensor(ns: &str) -> StreamWatcher<shm_types::SensorSample> {
    StreamWatcher::start(ns, |n| &n.sensor)
}

/// Watches the plant's joint states (`<ns>/joint_state`).
pub fn watch_joints(ns: &str) -> StreamWatcher<shm_types::JointState> {
    StreamWatcher::start(ns, |n| &n.joint_state)
}

// ------------------------------------------------------------------ faults

/// How the daemon reacted to a fault, measured on its command stream.
#[derive(Debug, Clone, Copy)]
pub struct Detection {
    /// First command flagged with the fault.
    pub first: shm_types::JointVelocityCommand,
    /// Daemon ticks stamped at or after the moment the fault became
    /// detectable that still went out unflagged (0: detected on the first
    /// tick that could see it).
    pub ticks_late: u64,
}

/// Finds the first command (stamped at or after `after_ns`) carrying any of
/// `bits`, and counts the unflagged ticks between `detectable_ns(first)`
/// and it. `detectable_ns` gets the first flagged command, so stale-input
/// faults can date detectability from the sample stamps it echoes.
pub fn detection(
    commands: &[shm_types::JointVelocityCommand],
    after_ns: u64,
    bits: u32,
    detectable_ns: impl Fn(&shm_types::JointVelocityCommand) -> u64,
) -> Option<Detection> {
    let first = *commands
        .iter()
        .find(|c| c.stamp_ns >= after_ns && c.fault & bits != 0)?;
    let from = detectable_ns(&first);
    let ticks_late = commands
        .iter()
        .filter(|c| c.stamp_ns >= from && c.tick < first.tick && c.fault & bits == 0)
        .count() as u64;
    Some(Detection { first, ticks_late })
}

// ------------------------------------------------------------------ clients

impl Rig {
    /// Starts another servod on this namespace without keeping it in the rig.
    pub fn spawn_daemon(&self, extra: &[&str]) -> Proc {
        Proc::spawn("servod", &self.with_ns(extra))
    }

    /// SIGKILLs a process of the rig and reaps it; returns its pid.
    pub fn kill(slot: &mut Option<Proc>) -> i32 {
        let mut p = slot.take().expect("process to kill");
        let pid = p.pid();
        p.signal(libc::SIGKILL);
        let status = p.wait_exit(Duration::from_secs(5));
        assert!(status.is_some(), "{} (pid {pid}) survived SIGKILL", p.name);
        pid
    }

    /// `servoctl watch --json --count N`: the telemetry records it printed.
    pub fn servoctl_watch_json(&self, count: u64) -> Vec<Value> {
        let n = count.to_string();
        let out = self.servoctl(&["watch", "--json", "--count", &n]);
        assert!(
            out.status.success(),
            "servoctl watch failed: {}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("watch printed {l:?}: {e}")))
            .collect()
    }

    /// Runs servoctl as another user and group (needs root; `None` if the
    /// process could not be started as that user). The binary is run from a
    /// copy in a fresh 0755 directory: the clone (and so `target/`) may sit
    /// under a directory that user cannot enter (a `mktemp -d` folder is
    /// 0700), and what is tested is iceoryx2's permissions, not the clone's.
    /// `servoctl --version` is run first and must succeed, so a refusal
    /// afterwards cannot come from a binary the user cannot execute.
    pub fn servoctl_as(&self, uid: u32, gid: u32, args: &[&str]) -> Option<Output> {
        use std::os::unix::fs::PermissionsExt;
        use std::os::unix::process::CommandExt;
        let dir = tempfile::Builder::new()
            .prefix("servoctl-as-")
            .tempdir()
            .expect("temp dir for the servoctl copy");
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755))
            .expect("chmod 0755");
        let exe = dir.path().join("servoctl");
        std::fs::copy(bin("servoctl"), &exe).expect("copy servoctl");
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755))
            .expect("chmod servoctl");
        let run = |args: &[String]| {
            Command::new(&exe)
                .args(args)
                .current_dir(dir.path())
                .uid(uid)
                .gid(gid)
                .output()
                .ok()
        };
        let version = run(&["--version".to_string()])?;
        assert!(
            version.status.success(),
            "uid {uid} cannot run the copy of servoctl at {}: {}",
            exe.display(),
            String::from_utf8_lossy(&version.stderr)
        );
        let mut full = self.with_ns(&[]);
        full.extend(args.iter().map(|s| s.to_string()));
        run(&full)
    }
}

/// A request-response client of `<ns>/control` used as a misbehaving
/// client would: raw payloads, garbage bytes, requests it never waits for.
pub struct RawControlClient {
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    _service: iceoryx2::service::port_factory::request_response::PortFactory<
        iceoryx2::prelude::ipc::Service,
        shm_types::ControlRequest,
        (),
        shm_types::ControlResponse,
        (),
    >,
    client: iceoryx2::port::client::Client<
        iceoryx2::prelude::ipc::Service,
        shm_types::ControlRequest,
        (),
        shm_types::ControlResponse,
        (),
    >,
}

impl RawControlClient {
    pub fn open(ns: &str) -> Self {
        use iceoryx2::prelude::*;
        set_log_level_from_env_or(LogLevel::Error);
        let name = shm_types::ServiceNames::new(ns).expect("namespace").control;
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("node");
        let service_name: ServiceName = name.as_str().try_into().expect("name");
        let service = node
            .service_builder(&service_name)
            .request_response::<shm_types::ControlRequest, shm_types::ControlResponse>()
            .open()
            .expect("control service (is servod running?)");
        let client = service.client_builder().create().expect("client");
        Self {
            _node: node,
            _service: service,
            client,
        }
    }

    /// Sends `req` as is and waits up to `timeout` for its response.
    pub fn call(
        &self,
        req: shm_types::ControlRequest,
        timeout: Duration,
    ) -> Option<shm_types::ControlResponse> {
        let pending = self.client.send_copy(req).expect("send request");
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Ok(Some(r)) = pending.receive() {
                return Some(*r.payload());
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        None
    }

    /// Sends `req` and drops the pending response at once (never reads it).
    pub fn send_and_forget(&self, req: shm_types::ControlRequest) {
        let pending = self.client.send_copy(req).expect("send request");
        drop(pending);
    }
}

/// A `ControlRequest` whose every byte is `bytes` repeated (any bit pattern
/// is a valid value of its integer and float fields).
pub fn garbage_request(bytes: &[u8]) -> shm_types::ControlRequest {
    let mut req = shm_types::ControlRequest::default();
    let size = core::mem::size_of::<shm_types::ControlRequest>();
    // SAFETY: ControlRequest is repr(C) plain data made only of integers,
    // floats and byte arrays, for which every bit pattern is valid.
    let raw = unsafe {
        std::slice::from_raw_parts_mut(&mut req as *mut shm_types::ControlRequest as *mut u8, size)
    };
    for (i, b) in raw.iter_mut().enumerate() {
        *b = bytes[i % bytes.len()];
    }
    req
}

// ------------------------------------------------------------------ load

/// Busy-loop processes (`sh -c 'while :; do :; done'`), one per CPU asked,
/// killed and reaped when dropped.
pub struct CpuStress {
    children: Vec<Child>,
}

impl CpuStress {
    pub fn start(n: usize) -> Self {
        let children = (0..n)
            .map(|_| {
                Command::new("sh")
                    .args(["-c", "while :; do :; done"])
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .spawn()
                    .expect("start a busy loop")
            })
            .collect();
        Self { children }
    }

    /// Process ids of the busy loops.
    pub fn pids(&self) -> Vec<u32> {
        self.children.iter().map(|c| c.id()).collect()
    }
}

impl Drop for CpuStress {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// CPU time the hypervisor took from this VM so far, summed over its
/// CPUs, s (`steal` of /proc/stat's `cpu` line; 0 where not reported).
pub fn stolen_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    let ticks: f64 = stat
        .lines()
        .next()
        .and_then(|l| l.split_whitespace().nth(8))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0);
    // SAFETY: sysconf only reads a constant.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    if hz > 0.0 {
        ticks / hz
    } else {
        0.0
    }
}

/// CPU time (user + system) a process has used so far, s (from /proc).
pub fn cpu_time_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the command name (which is in parentheses).
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    (ticks(11) + ticks(12)) / hz.max(1.0)
}

// ------------------------------------------------------------------ shm

/// The `/dev/shm/iox2_*` files a process has mapped (from /proc/<pid>/maps).
pub fn iox2_shm_files_of(pid: i32) -> Vec<PathBuf> {
    let maps = std::fs::read_to_string(format!("/proc/{pid}/maps")).unwrap_or_default();
    let mut files: Vec<PathBuf> = maps
        .lines()
        .filter_map(|l| l.split_whitespace().nth(5))
        .filter(|p| p.starts_with("/dev/shm/iox2_"))
        .map(PathBuf::from)
        .collect();
    files.sort();
    files.dedup();
    files
}

/// Process ids of the iceoryx2 nodes whose process died without cleaning up.
pub fn dead_node_pids() -> Vec<i32> {
    use iceoryx2::node::NodeView;
    use iceoryx2::prelude::*;
    set_log_level_from_env_or(LogLevel::Error);
    let mut pids = Vec::new();
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = &state {
            if let Some(d) = view.details() {
                pids.push(d.process_id().value());
            }
        }
        CallbackProgression::Continue
    });
    pids
}
