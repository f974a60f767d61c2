//! End-to-end tests of `servoctl` against a fake rig that speaks the wire
//! protocol of servod and viper-sim (`harness = false`).
//!
//! This one executable plays three roles, chosen by the name it runs under:
//! - `servod`: a fake daemon (Status, Switch, SetGain, SetTarget, GetParam,
//!   SetParam; telemetry at ~1 kHz with an error that decays exponentially
//!   once a scheme other than `hold` is active, or stays put in `stuck` mode);
//! - `viper-sim`: a fake plant (joint_state, plant_control Enable);
//! - anything else: the test runner, which symlinks itself as `servod` and
//!   `viper-sim` in a temporary directory and runs `servoctl` against them.
//!
//! The fakes check the protocol from servoctl's side; the real binaries are
//! covered by the workspace's `tests/` crate.

use anyhow::{anyhow, Result};
use iceoryx2::prelude::*;
use realtime::clock::now_ns;
use shm_types::{
    ControlRequest, ControlResponse, FixedText, JointState, ParamInfo, PlantRequest,
    PlantRequestCode, PlantResponse, PlantState, RequestCode, ResponseCode, StatusSnapshot,
    Telemetry,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

static STOP: AtomicBool = AtomicBool::new(false);

const SCHEMES: [&str; 3] = ["hold", "classic", "gpm"];
const INITIAL_ERROR_PX: f64 = 40.0;
const PERIOD: Duration = Duration::from_millis(1);

fn namespace_arg() -> Result<String> {
    let args: Vec<String> = std::env::args().collect();
    let i = args
        .iter()
        .position(|a| a == "--namespace")
        .ok_or_else(|| anyhow!("--namespace"))?;
    args.get(i + 1)
        .cloned()
        .ok_or_else(|| anyhow!("--namespace needs a value"))
}

fn node() -> Result<Node<ipc::Service>> {
    set_log_level(LogLevel::Error);
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("{e:?}"))
}

fn ok(id: u64, message: &str) -> ControlResponse {
    ControlResponse {
        id,
        message: FixedText::new(message),
        ..ControlResponse::default()
    }
}

fn refuse(id: u64, code: ResponseCode, message: &str) -> ControlResponse {
    ControlResponse {
        code: code.code(),
        ..ok(id, message)
    }
}

/// State of the fake daemon.
struct FakeDaemon {
    scheme: String,
    lambda: f64,
    interaction: f64,
    error_px: f64,
    target: [f64; 6],
    ticks: u64,
    stuck: bool,
    started_ns: u64,
}

impl FakeDaemon {
    fn param(&self, scheme: &str, index: u32, id: u64) -> ControlResponse {
        let mut r = ok(id, "");
        let (name, unit, help, value, default, min, max) = match index {
            0 => ("lambda", "1/s", "gain λ", self.lambda, 0.5, 0.0, 10.0),
            _ => (
                "interaction",
                "",
                "interaction matrix (choices: 0=current 1=desired 2=mean)",
                self.interaction,
                0.0,
                0.0,
                2.0,
            ),
        };
        r.param = ParamInfo {
            name: FixedText::new(&format!("{scheme}.{name}")),
            unit: FixedText::new(unit),
            help: FixedText::new(help),
            _pad: 0,
            value,
            default_value: default,
            min,
            max,
            index,
            count: 2,
        };
        r
    }

    fn handle(&mut self, q: &ControlRequest) -> ControlResponse {
        let id = q.id;
        let Ok(code) = q.kind() else {
            return refuse(id, ResponseCode::Malformed, "malformed request");
        };
        let name = q.name.as_str().unwrap_or("").to_string();
        let known = |s: &str| SCHEMES.contains(&s);
        let unknown = |s: &str| {
            refuse(
                id,
                ResponseCode::UnknownScheme,
                &format!("unknown scheme {s:?}; available: {}", SCHEMES.join(", ")),
            )
        };
        match code {
            RequestCode::Status => {
                let mut r = ok(id, "");
                r.status = StatusSnapshot {
                    scheme: FixedText::new(&self.scheme),
                    ticks: self.ticks,
                    missed_deadlines: 2,
                    worst_compute_ns: 42_000,
                    lambda: self.lambda,
                    error_px: self.error_px,
                    error_norm: self.error_px / 800.0,
                    period_ns: 1_000_000,
                    uptime_ns: now_ns() - self.started_ns,
                    pid: std::process::id(),
                    rt_requested: 0b111,
                    rt_granted: 0b010,
                    target: self.target,
                    ..StatusSnapshot::default()
                };
                r
            }
            RequestCode::Switch if known(&name) => {
                self.scheme = name.clone();
                ControlResponse {
                    applied_tick: self.ticks + 1,
                    ..ok(id, &format!("switched to {name}"))
                }
            }
            RequestCode::Switch => unknown(&name),
            RequestCode::SetGain if !q.value.is_finite() => {
                refuse(id, ResponseCode::NotFinite, "lambda must be finite")
            }
            RequestCode::SetGain if !(0.0..=10.0).contains(&q.value) => refuse(
                id,
                ResponseCode::OutOfRange,
                &format!(
                    "{}.lambda = {} is outside [0, 10] 1/s",
                    self.scheme, q.value
                ),
            ),
            RequestCode::SetGain => {
                self.lambda = q.value;
                ok(id, &format!("{}.lambda = {}", self.scheme, q.value))
            }
            RequestCode::SetTarget => {
                self.target = q.values;
                ok(id, "target set")
            }
            RequestCode::GetParam => {
                let scheme = if name.is_empty() {
                    self.scheme.clone()
                } else {
                    name
                };
                if !known(&scheme) {
                    return unknown(&scheme);
                }
                self.param(&scheme, q.index, id)
            }
            RequestCode::SetParam => {
                let (scheme, param) = name.split_once('.').unwrap_or((&name, ""));
                if !known(scheme) {
                    return unknown(scheme);
                }
                match (param, q.choice.as_str().unwrap_or("")) {
                    ("interaction", "current") => self.interaction = 0.0,
                    ("interaction", "desired") => self.interaction = 1.0,
                    ("interaction", "mean") => self.interaction = 2.0,
                    ("interaction", c) => {
                        return refuse(id, ResponseCode::OutOfRange, &format!("no choice {c:?}"))
                    }
                    ("lambda", "") => self.lambda = q.value,
                    _ => {
                        return refuse(
                            id,
                            ResponseCode::UnknownParameter,
                            &format!("{scheme} has no parameter {param:?}"),
                        )
                    }
                }
                ok(id, &format!("{name} set"))
            }
        }
    }
}

fn fake_servod() -> Result<()> {
    let ns = namespace_arg()?;
    let stuck = std::env::var("FAKE_RIG_MODE").is_ok_and(|m| m == "stuck");
    let node = node()?;
    let control = node
        .service_builder(&ServiceName::new(&format!("{ns}/control")).map_err(|e| anyhow!("{e:?}"))?)
        .request_response::<ControlRequest, ControlResponse>()
        .max_clients(16)
        .max_servers(2)
        .max_nodes(32)
        .open_or_create()?;
    let server = control
        .server_builder()
        .create()
        .map_err(|e| anyhow!("{e:?}"))?;
    let telemetry = node
        .service_builder(
            &ServiceName::new(&format!("{ns}/telemetry")).map_err(|e| anyhow!("{e:?}"))?,
        )
        .publish_subscribe::<Telemetry>()
        .history_size(1)
        .subscriber_max_buffer_size(16)
        .max_publishers(2)
        .max_subscribers(16)
        .max_nodes(32)
        .open_or_create()?;
    let publisher = telemetry
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("{e:?}"))?;
    let mut d = FakeDaemon {
        scheme: "hold".into(),
        lambda: 2.0,
        interaction: 0.0,
        error_px: INITIAL_ERROR_PX,
        target: [0.0; 6],
        ticks: 0,
        stuck,
        started_ns: now_ns(),
    };
    println!("fake servod on {ns}");
    while !STOP.load(Ordering::Relaxed) {
        while let Some(active) = server.receive().map_err(|e| anyhow!("{e:?}"))? {
            let response = d.handle(active.payload());
            active.send_copy(response).map_err(|e| anyhow!("{e:?}"))?;
        }
        d.ticks += 1;
        if d.scheme != "hold" && !d.stuck {
            d.error_px *= (-d.lambda * PERIOD.as_secs_f64()).exp();
        }
        let t = Telemetry {
            seq: d.ticks,
            tick: d.ticks,
            stamp_ns: now_ns(),
            scheme: FixedText::new(&d.scheme),
            error_px: d.error_px,
            error_norm: d.error_px / 800.0,
            lambda: d.lambda,
            task_rank: 6,
            compute_ns: 20_000,
            missed_deadlines: 2,
            worst_compute_ns: 42_000,
            ..Telemetry::default()
        };
        publisher.send_copy(t).map_err(|e| anyhow!("{e:?}"))?;
        std::thread::sleep(PERIOD);
    }
    println!("fake servod stopping");
    Ok(())
}

fn fake_plant() -> Result<()> {
    let ns = namespace_arg()?;
    let node = node()?;
    let joints = node
        .service_builder(
            &ServiceName::new(&format!("{ns}/joint_state")).map_err(|e| anyhow!("{e:?}"))?,
        )
        .publish_subscribe::<JointState>()
        .history_size(1)
        .open_or_create()?;
    let publisher = joints
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("{e:?}"))?;
    let control = node
        .service_builder(
            &ServiceName::new(&format!("{ns}/plant_control")).map_err(|e| anyhow!("{e:?}"))?,
        )
        .request_response::<PlantRequest, PlantResponse>()
        .open_or_create()?;
    let server = control
        .server_builder()
        .create()
        .map_err(|e| anyhow!("{e:?}"))?;
    let mut state = JointState {
        n_joints: 6,
        q_min: [-3.0; shm_types::MAX_JOINTS],
        q_max: [3.0; shm_types::MAX_JOINTS],
        plant_state: PlantState::Stopped.code(),
        ..JointState::default()
    };
    println!("fake viper-sim on {ns}");
    while !STOP.load(Ordering::Relaxed) {
        while let Some(active) = server.receive().map_err(|e| anyhow!("{e:?}"))? {
            let request = *active.payload();
            let mut response = PlantResponse {
                id: request.id,
                ..PlantResponse::default()
            };
            if request.code == PlantRequestCode::Enable.code() {
                state.plant_state = PlantState::VelocityControl.code();
                println!("fake viper-sim: enable request");
            } else {
                response.code = ResponseCode::Refused.code();
            }
            response.joint_state = state;
            active.send_copy(response).map_err(|e| anyhow!("{e:?}"))?;
        }
        state.seq += 1;
        state.stamp_ns = now_ns();
        publisher.send_copy(state).map_err(|e| anyhow!("{e:?}"))?;
        std::thread::sleep(PERIOD);
    }
    println!("fake viper-sim stopping");
    Ok(())
}

// ------------------------------------------------------------------ runner

fn servoctl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servoctl"))
        .args(args)
        .output()
        .expect("servoctl starts")
}

fn unique(tag: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("fr-{tag}-{}-{nanos}", std::process::id())
}

/// The fakes as `servod` / `viper-sim` in a fresh directory.
fn fake_bin_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(unique(tag));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let me = std::env::current_exe().expect("own path");
    for name in ["servod", "viper-sim"] {
        std::os::unix::fs::symlink(&me, dir.join(name)).expect("symlink");
    }
    dir
}

/// `servoctl demo` wired to the fakes in `dir`, logs in `dir/logs`.
fn demo_command(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_servoctl"));
    c.arg("demo")
        .arg("--servod")
        .arg(dir.join("servod"))
        .arg("--viper-sim")
        .arg(dir.join("viper-sim"))
        .arg("--log-dir")
        .arg(dir.join("logs"));
    c
}

/// A fake daemon started directly, killed on drop.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_fake_servod(ns: &str, dir: &Path) -> Running {
    let child = Command::new(dir.join("servod"))
        .args(["--namespace", ns])
        .stdout(Stdio::null())
        .spawn()
        .expect("fake servod starts");
    let t0 = Instant::now();
    while !servoctl(&["--namespace", ns, "status"]).status.success() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "fake servod must come up"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    Running(child)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn requests_follow_the_protocol_and_refusals_exit_two() {
    let dir = fake_bin_dir("proto");
    let ns = unique("proto");
    let _daemon = start_fake_servod(&ns, &dir);
    let run = |args: &[&str]| {
        let mut all = vec!["--namespace", ns.as_str()];
        all.extend_from_slice(args);
        servoctl(&all)
    };

    let o = run(&["status", "--json"]);
    assert!(o.status.success(), "status: {}", stderr(&o));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).expect("status JSON");
    assert_eq!(json["scheme"], "hold", "scheme from the snapshot");
    assert_eq!(json["worst_compute_us"], 42.0, "ns → µs");
    assert_eq!(
        json["rt_granted"],
        serde_json::json!(["mlockall"]),
        "rt bits named"
    );

    let o = run(&["switch", "x"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "unknown scheme refused: {}",
        stderr(&o)
    );
    assert_eq!(
        stderr(&o).trim(),
        "error: unknown scheme \"x\"; available: hold, classic, gpm",
        "the daemon's message, prefixed"
    );

    let o = run(&["switch", "gpm", "--json"]);
    assert!(o.status.success(), "switch gpm: {}", stderr(&o));
    let ack: serde_json::Value = serde_json::from_slice(&o.stdout).expect("ack JSON");
    assert!(
        ack["applied_tick"].as_u64().is_some_and(|t| t > 0),
        "applied tick: {ack}"
    );

    let o = run(&["gain", "50"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "out-of-range gain: {}",
        stderr(&o)
    );
    assert!(
        stderr(&o).contains("outside [0, 10]"),
        "range message: {}",
        stderr(&o)
    );
    assert!(run(&["gain", "1.5"]).status.success(), "gain 1.5 accepted");

    let o = run(&[
        "target",
        "--translation",
        "0",
        "0",
        "0.6",
        "--thetau-deg",
        "0",
        "0",
        "90",
    ]);
    assert!(o.status.success(), "target: {}", stderr(&o));
    let json: serde_json::Value =
        serde_json::from_slice(&run(&["status", "--json"]).stdout).expect("status JSON");
    let rz = json["target_thetau_rad"][2].as_f64().expect("θu_z");
    assert!(
        (rz - std::f64::consts::FRAC_PI_2).abs() < 1e-12,
        "90 deg arrives as π/2: {rz}"
    );
    assert_eq!(json["lambda_per_s"], 1.5, "gain applied");

    let o = run(&["params", "--json"]);
    assert!(o.status.success(), "params: {}", stderr(&o));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).expect("params JSON");
    assert_eq!(
        rows.as_array().map(Vec::len),
        Some(2),
        "both parameters listed: {rows}"
    );
    assert_eq!(rows[0]["name"], "gpm.lambda", "current scheme by default");
    let o = run(&["params", "nope"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "params of an unknown scheme refused"
    );

    assert!(
        run(&["set", "classic.interaction", "mean"])
            .status
            .success(),
        "choice accepted"
    );
    let o = run(&["params", "classic"]);
    assert!(
        stdout(&o)
            .lines()
            .nth(2)
            .is_some_and(|l| l.contains("classic.interaction  2 (mean)")),
        "{}",
        stdout(&o)
    );
    let o = run(&["set", "classic.bogus", "1"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "unknown parameter refused: {}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn watch_prints_every_sample_as_json_and_decimates_text() {
    let dir = fake_bin_dir("watch");
    let ns = unique("watch");
    let _daemon = start_fake_servod(&ns, &dir);

    let o = servoctl(&["--namespace", &ns, "watch", "--json", "--count", "50"]);
    assert!(o.status.success(), "watch --json: {}", stderr(&o));
    let ticks: Vec<u64> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("one JSON object per line"))
        .map(|v| v["tick"].as_u64().expect("tick"))
        .collect();
    assert_eq!(ticks.len(), 50, "--count 50 lines");
    let consecutive = ticks.windows(2).filter(|w| w[1] == w[0] + 1).count();
    assert!(
        consecutive >= 45,
        "JSON keeps (nearly) every sample: {ticks:?}"
    );

    let t0 = Instant::now();
    let o = servoctl(&["--namespace", &ns, "watch", "--count", "3"]);
    let took = t0.elapsed();
    assert!(o.status.success(), "watch: {}", stderr(&o));
    let lines: Vec<String> = stdout(&o).lines().map(String::from).collect();
    assert_eq!(lines.len(), 3, "three text lines: {lines:?}");
    assert!(
        lines[0].starts_with("tick") && lines[0].contains("hold"),
        "line: {}",
        lines[0]
    );
    assert!(
        took >= Duration::from_millis(180),
        "10 Hz: 3 lines need ≥ 200 ms, took {took:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn demo_converges_enables_the_plant_and_stops_its_children() {
    let dir = fake_bin_dir("demo");
    let logs = dir.join("logs");
    let o = demo_command(&dir)
        .args(["--json", "--timeout-s", "15"])
        .output()
        .expect("demo runs");
    assert_eq!(
        o.status.code(),
        Some(0),
        "converged → exit 0; stderr: {}",
        stderr(&o)
    );
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).expect("summary JSON");
    assert_eq!(s["converged"], true, "{s}");
    assert_eq!(s["scheme"], "classic", "default scheme");
    // 40 px → 0.5 px at λ = 2/s takes ln(80)/2 ≈ 2.19 s.
    let t = s["time_to_converge_s"].as_f64().expect("time");
    assert!((1.9..3.5).contains(&t), "time to converge ≈ 2.2 s, got {t}");
    assert!(
        s["final_error_px"].as_f64().is_some_and(|e| e < 0.5),
        "final error: {s}"
    );
    assert_eq!(s["worst_compute_us"], 42.0, "from Status");
    assert!(
        stderr(&o).contains("error"),
        "progress lines on stderr: {}",
        stderr(&o)
    );
    let plant_log = std::fs::read_to_string(logs.join("viper-sim.log")).expect("plant log");
    assert!(
        plant_log.contains("enable request"),
        "stopped plant enabled: {plant_log}"
    );
    assert!(
        plant_log.contains("stopping"),
        "plant stopped by SIGTERM: {plant_log}"
    );
    let daemon_log = std::fs::read_to_string(logs.join("servod.log")).expect("daemon log");
    assert!(
        daemon_log.contains("stopping"),
        "daemon stopped by SIGTERM: {daemon_log}"
    );
    let ns = s["namespace"].as_str().expect("namespace");
    let after = servoctl(&["--namespace", ns, "status"]);
    assert_eq!(after.status.code(), Some(1), "no daemon left on {ns}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn demo_that_does_not_converge_exits_three() {
    let dir = fake_bin_dir("stuck");
    let o = demo_command(&dir)
        .args(["--timeout-s", "1", "--scheme", "gpm"])
        .env("FAKE_RIG_MODE", "stuck")
        .output()
        .expect("demo runs");
    assert_eq!(
        o.status.code(),
        Some(3),
        "not converged → 3; stderr: {}",
        stderr(&o)
    );
    let text = stdout(&o);
    assert!(
        text.contains("NOT converged within 1.0 s"),
        "verdict: {text}"
    );
    assert!(text.contains("40.00 px"), "final error: {text}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn demo_with_an_unknown_scheme_is_refused_and_cleans_up() {
    let dir = fake_bin_dir("unknown");
    let t0 = Instant::now();
    let o = demo_command(&dir)
        .args(["--scheme", "nope"])
        .output()
        .expect("demo runs");
    assert_eq!(
        o.status.code(),
        Some(2),
        "refused → 2; stderr: {}",
        stderr(&o)
    );
    assert!(
        stderr(&o).contains("\"nope\": unknown scheme"),
        "message: {}",
        stderr(&o)
    );
    assert!(
        t0.elapsed() < Duration::from_secs(8),
        "children stopped promptly"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn main() {
    let me = std::env::args().next().unwrap_or_default();
    let role = Path::new(&me)
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("")
        .to_string();
    if role == "servod" || role == "viper-sim" {
        let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::Relaxed));
        let result = if role == "servod" {
            fake_servod()
        } else {
            fake_plant()
        };
        if let Err(e) = result {
            eprintln!("fake {role}: {e:#}");
            std::process::exit(1);
        }
        return;
    }
    let tests: [(&str, fn()); 5] = [
        (
            "requests_follow_the_protocol_and_refusals_exit_two",
            requests_follow_the_protocol_and_refusals_exit_two,
        ),
        (
            "watch_prints_every_sample_as_json_and_decimates_text",
            watch_prints_every_sample_as_json_and_decimates_text,
        ),
        (
            "demo_converges_enables_the_plant_and_stops_its_children",
            demo_converges_enables_the_plant_and_stops_its_children,
        ),
        (
            "demo_that_does_not_converge_exits_three",
            demo_that_does_not_converge_exits_three,
        ),
        (
            "demo_with_an_unknown_scheme_is_refused_and_cleans_up",
            demo_with_an_unknown_scheme_is_refused_and_cleans_up,
        ),
    ];
    if std::env::args().any(|a| a == "--list") {
        for (name, _) in tests {
            println!("{name}: test");
        }
        return;
    }
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let mut failed = 0;
    for (name, test) in tests {
        if !filter.is_empty() && !filter.iter().any(|f| name.contains(f.as_str())) {
            continue;
        }
        let result = std::panic::catch_unwind(test);
        println!(
            "test {name} ... {}",
            if result.is_ok() { "ok" } else { "FAILED" }
        );
        failed += usize::from(result.is_err());
    }
    if failed > 0 {
        println!("{failed} test(s) failed");
        std::process::exit(1);
    }
}
