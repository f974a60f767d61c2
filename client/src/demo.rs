//! `servoctl demo`: start `servod` and then `viper-sim` (found next to
//! `servoctl`) on a private namespace `demo-<pid>` in real-time mode, servo
//! to a target pose with one scheme, stop when the feature error has settled,
//! report.
//!
//! The children are supervised by `crate::children::Children`: their own
//! process group, logs in `--log-dir`, stopped on drop with `SIGTERM`, up to
//! `STOP_GRACE`, then `SIGKILL`.

use crate::binaries::{build_siblings_under_cargo, resolve_binaries};
use crate::children::{self, Children};
use crate::interrupt::check_interrupt;
use anyhow::{anyhow, Context, Result};
use client::output::DemoSummary;
use client::rpc::{self, ControlClient, NotRunning, Refused, Session};
use client::telemetry::{self, Reader};
use realtime::clock::now_ns;
use shm_types::{ControlRequest, FixedText, PlantRequestCode, PlantState, RequestCode, Telemetry};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long the daemon and the plant get to come up.
pub const STARTUP_TIMEOUT: Duration = Duration::from_secs(10);

/// How long a child gets between `SIGTERM` and `SIGKILL`.
pub const STOP_GRACE: Duration = Duration::from_secs(2);

/// Progress report period.
const PROGRESS_PERIOD: Duration = Duration::from_millis(250);

/// Default desired pose c*Mo: 0.5 m in front of the camera, no rotation
/// (translation m, θu rad).
pub const DEFAULT_TARGET: [f64; 6] = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0];

/// Validated options of a demo run.
#[derive(Debug, Clone)]
pub struct DemoPlan {
    pub scheme: String,
    pub servod: PathBuf,
    pub viper_sim: PathBuf,
    pub config: Option<PathBuf>,
    pub plant_config: Option<PathBuf>,
    /// c*Mo: translation m, θu rad.
    pub target: [f64; 6],
    pub timeout: Duration,
    pub threshold_px: f64,
    pub settle: Duration,
    /// `--robot …` arguments for both servod and viper-sim (empty: the Viper).
    pub robot_args: Vec<String>,
    /// Arguments for viper-sim only (the start pose of the arm).
    pub plant_extra: Vec<String>,
    /// Where the children's logs go, and whether we made (and may remove) it.
    pub log_dir: PathBuf,
    pub log_dir_is_temporary: bool,
    /// `--camera rendered`: servod-vision, started between servod and the plant.
    pub vision: Option<PathBuf>,
    /// `--robot franka-sim`: franka-sim, franka-plant and the virtual
    /// camera instead of viper-sim.
    pub franka: Option<crate::demo_franka::FrankaSimPlan>,
}

/// Decides when the error has settled: `error_px < threshold_px` on every
/// sample for `settle` of sample time (`stamp_ns`). A NaN error (fault, no
/// image task) or one sample above the threshold restarts the window.
#[derive(Debug, Clone)]
pub struct ConvergenceDetector {
    threshold_px: f64,
    settle_ns: u64,
    below_since_ns: Option<u64>,
}

impl ConvergenceDetector {
    pub fn new(threshold_px: f64, settle: Duration) -> Self {
        Self {
            threshold_px,
            settle_ns: settle.as_nanos() as u64,
            below_since_ns: None,
        }
    }

    /// Feeds one sample; returns the stamp at which the settled window began
    /// once it has lasted `settle`.
    pub fn feed(&mut self, stamp_ns: u64, error_px: f64) -> Option<u64> {
        let below = error_px.is_finite() && error_px < self.threshold_px;
        if !below {
            self.below_since_ns = None;
            return None;
        }
        let since = *self.below_since_ns.get_or_insert(stamp_ns);
        (stamp_ns.saturating_sub(since) >= self.settle_ns).then_some(since)
    }
}

/// Polls `Status` until the daemon answers (children checked meanwhile).
fn wait_for_daemon(control: &ControlClient, children: &mut Children, ns: &str) -> Result<()> {
    let deadline = Instant::now() + STARTUP_TIMEOUT;
    loop {
        children.check_alive()?;
        check_interrupt()?;
        let error = match control.call(
            ControlRequest::new(RequestCode::Status),
            rpc::RESPONSE_TIMEOUT,
        ) {
            Ok(response) => match rpc::check(&response) {
                Ok(()) => return Ok(()),
                Err(refused) => return Err(refused.into()),
            },
            Err(e) => e,
        };
        if Instant::now() >= deadline {
            return Err(error.context(format!(
                "servod did not answer Status within {} s on namespace {ns}",
                STARTUP_TIMEOUT.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits for the plant's joint state and enables velocity control if the
/// plant is stopped (an emergency stop is left alone and reported).
fn ensure_plant_enabled(session: &Session, children: &mut Children) -> Result<()> {
    let deadline = Instant::now() + STARTUP_TIMEOUT;
    let mut reader = loop {
        children.check_alive()?;
        check_interrupt()?;
        match telemetry::open_joint_state(session) {
            Ok(r) => break r,
            Err(e) if e.is::<NotRunning>() && Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(50))
            }
            Err(e) => return Err(e.context("viper-sim did not come up")),
        }
    };
    let state = loop {
        children.check_alive()?;
        check_interrupt()?;
        if let Some(j) = reader.wait_next(Duration::from_millis(100))? {
            break j;
        }
        if Instant::now() >= deadline {
            return Err(anyhow!(
                "viper-sim publishes no joint state (waited {} s)",
                STARTUP_TIMEOUT.as_secs()
            ));
        }
    };
    match PlantState::try_from(state.plant_state) {
        Ok(PlantState::VelocityControl) => Ok(()),
        Ok(PlantState::Stopped) => {
            let response = rpc::plant_request(session, PlantRequestCode::Enable)?;
            if response.code == 0 {
                tracing::info!("plant enabled");
                Ok(())
            } else {
                Err(anyhow!("viper-sim refused Enable: {}", response.message))
            }
        }
        Ok(PlantState::EmergencyStop) => Err(anyhow!("viper-sim is in emergency stop")),
        Err(e) => Err(anyhow!("viper-sim reports an {e}")),
    }
}

/// Progress lines on stderr: rewritten in place on a terminal.
struct Progress {
    tty: bool,
    last: Option<Instant>,
    dirty: bool,
}

impl Progress {
    fn new() -> Self {
        Self {
            tty: std::io::stderr().is_terminal(),
            last: None,
            dirty: false,
        }
    }

    fn update(&mut self, elapsed: Duration, t: Option<&Telemetry>) {
        let now = Instant::now();
        if self
            .last
            .is_some_and(|l| now.duration_since(l) < PROGRESS_PERIOD)
        {
            return;
        }
        self.last = Some(now);
        let line = match t {
            Some(t) => format!(
                "t = {:6.2} s  error {:>9} px  ‖e‖ {:.3e}  fault {}",
                elapsed.as_secs_f64(),
                if t.error_px.is_finite() {
                    format!("{:.2}", t.error_px)
                } else {
                    "n/a".into()
                },
                t.error_norm,
                shm_types::fault::describe(t.fault)
            ),
            None => format!("t = {:6.2} s  (no telemetry yet)", elapsed.as_secs_f64()),
        };
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[K{line}");
            self.dirty = true;
        } else {
            let _ = writeln!(err, "{line}");
        }
    }

    fn finish(&mut self) {
        if self.dirty {
            eprintln!();
            self.dirty = false;
        }
    }
}

/// What the servoing loop saw.
struct Servoed {
    converged_at_ns: Option<u64>,
    last: Option<Telemetry>,
    samples: u64,
}

/// Reads telemetry until converged, `timeout`, Ctrl-C or a dead child.
fn servo(
    plan: &DemoPlan,
    reader: &mut Reader<Telemetry>,
    children: &mut Children,
    applied_tick: u64,
    started: Instant,
) -> Result<Servoed> {
    let mut detector = ConvergenceDetector::new(plan.threshold_px, plan.settle);
    let mut progress = Progress::new();
    let mut out = Servoed {
        converged_at_ns: None,
        last: None,
        samples: 0,
    };
    let mut last_sample = Instant::now();
    let result = loop {
        if let Err(e) = children.check_alive().and_then(|()| check_interrupt()) {
            break Err(e);
        }
        loop {
            match reader.next() {
                Ok(Some(t)) => {
                    out.samples += 1;
                    last_sample = Instant::now();
                    if t.tick < applied_tick {
                        continue;
                    }
                    out.last = Some(t);
                    if let Some(since) = detector.feed(t.stamp_ns, t.error_px) {
                        out.converged_at_ns = Some(since);
                        break;
                    }
                }
                Ok(None) => break,
                Err(e) => return Err(e),
            }
        }
        progress.update(started.elapsed(), out.last.as_ref());
        if out.converged_at_ns.is_some() || started.elapsed() >= plan.timeout {
            break Ok(());
        }
        if last_sample.elapsed() >= telemetry::STALL_TIMEOUT {
            break Err(anyhow!(
                "servod stopped publishing telemetry for {} s",
                telemetry::STALL_TIMEOUT.as_secs()
            ));
        }
        std::thread::sleep(telemetry::POLL);
    };
    progress.finish();
    result.map(|()| out)
}

/// Runs the whole demo and returns its summary (children stopped on return).
pub fn run(plan: &DemoPlan) -> Result<DemoSummary> {
    let ns = format!("demo-{}", std::process::id());
    std::fs::create_dir_all(&plan.log_dir)
        .with_context(|| format!("cannot create the log directory {}", plan.log_dir.display()))?;
    let mut children = Children::new(STOP_GRACE);
    let result = run_with(plan, &ns, &mut children);
    // In start order, so the daemon goes first and publishes zero velocity
    // while the plant still listens.
    children.stop_all();
    match &result {
        Ok(_) if plan.log_dir_is_temporary => {
            let _ = std::fs::remove_dir_all(&plan.log_dir);
        }
        Ok(_) => {}
        Err(_) => eprintln!(
            "note: logs of servod and viper-sim are in {}",
            plan.log_dir.display()
        ),
    }
    result
}

fn run_with(plan: &DemoPlan, ns: &str, children: &mut Children) -> Result<DemoSummary> {
    if let Some(f) = &plan.franka {
        return crate::demo_franka::run_with(plan, f, ns, children);
    }
    let started = Instant::now();
    let mut plant_args = vec!["--namespace".to_string(), ns.to_string()];
    if let Some(c) = &plan.plant_config {
        plant_args.extend(["--config".to_string(), c.display().to_string()]);
    }
    plant_args.extend(plan.robot_args.iter().cloned());
    plant_args.extend(plan.plant_extra.iter().cloned());
    if plan.vision.is_some() {
        plant_args.extend(crate::demo_camera::plant_args());
    }
    let mut daemon_args = vec!["--namespace".to_string(), ns.to_string()];
    if let Some(c) = &plan.config {
        daemon_args.extend(["--config".to_string(), c.display().to_string()]);
    }
    daemon_args.extend(plan.robot_args.iter().cloned());
    if plan.vision.is_some() {
        daemon_args.extend(crate::demo_camera::daemon_args());
    }
    // The daemon first, and the plant only once it answers: servod then owns
    // the settings of every shared service, whatever the plant would pick.
    let session = Session::open(ns)?;
    let control = session.control()?;
    let daemon_log = plan.log_dir.join("servod.log");
    children.spawn("servod", &plan.servod, &daemon_args, daemon_log)?;
    wait_for_daemon(&control, children, ns)?;
    if let Some(vision) = &plan.vision {
        let log = plan.log_dir.join("servod-vision.log");
        children.spawn(
            "servod-vision",
            vision,
            &crate::demo_camera::vision_args(ns),
            log,
        )?;
    }
    let plant_log = plan.log_dir.join("viper-sim.log");
    children.spawn("viper-sim", &plan.viper_sim, &plant_args, plant_log)?;
    ensure_plant_enabled(&session, children)?;
    eprintln!("demo: servod and viper-sim up on namespace {ns}");
    servo_rig(plan, ns, &session, &control, children, started)
}

/// Waits for servod, enables the plant and servoes a rig whose processes
/// are started (`servoctl demo --robot franka-sim`).
pub fn servo_started_rig(
    plan: &DemoPlan,
    ns: &str,
    children: &mut Children,
) -> Result<DemoSummary> {
    let started = Instant::now();
    let session = Session::open(ns)?;
    let control = session.control()?;
    wait_for_daemon(&control, children, ns)?;
    ensure_plant_enabled(&session, children)?;
    servo_rig(plan, ns, &session, &control, children, started)
}

/// Sets the target, switches to the scheme, servoes and reports.
fn servo_rig(
    plan: &DemoPlan,
    ns: &str,
    session: &Session,
    control: &ControlClient,
    children: &mut Children,
    started: Instant,
) -> Result<DemoSummary> {
    let mut reader = telemetry::open_telemetry(session)?;

    let mut target = ControlRequest::new(RequestCode::SetTarget);
    target.values = plan.target;
    control.request(target)?;
    let mut switch = ControlRequest::new(RequestCode::Switch);
    switch.name = FixedText::new(&plan.scheme);
    let switch_ns = now_ns();
    let servo_started = Instant::now();
    let applied_tick = control.request(switch)?.applied_tick;
    eprintln!(
        "demo: servoing with {} from tick {applied_tick}",
        plan.scheme
    );

    let servoed = servo(plan, &mut reader, children, applied_tick, servo_started)?;
    let status = control.status()?;
    let final_error_px = servoed.last.map_or(status.error_px, |t| t.error_px);
    Ok(DemoSummary {
        namespace: ns.to_string(),
        scheme: plan.scheme.clone(),
        converged: servoed.converged_at_ns.is_some(),
        time_to_converge_s: servoed
            .converged_at_ns
            .map(|since| since.saturating_sub(switch_ns) as f64 * 1e-9),
        final_error_px,
        threshold_px: plan.threshold_px,
        settle_s: plan.settle.as_secs_f64(),
        timeout_s: plan.timeout.as_secs_f64(),
        elapsed_s: started.elapsed().as_secs_f64(),
        ticks: status.ticks,
        missed_deadlines: status.missed_deadlines,
        worst_compute_us: status.worst_compute_ns as f64 * 1e-3,
        faults: client::output::fault_names(status.fault),
        telemetry_samples: servoed.samples,
        telemetry_dropped: reader.dropped,
    })
}

/// Longest `--timeout-s`, s (a day).
pub const MAX_TIMEOUT_S: f64 = 86_400.0;
/// Largest `--threshold-px`, px.
pub const MAX_THRESHOLD_PX: f64 = 10_000.0;
/// Longest `--settle-ms`, ms.
pub const MAX_SETTLE_MS: f64 = 60_000.0;

/// The shipped Panda: file (under the workspace), base and tip links.
pub const PANDA_URDF: &str = "robots/panda/panda.urdf";
pub const PANDA_BASE: &str = "panda_link0";
pub const PANDA_TIP: &str = "panda_link8";
/// The Panda's shipped camera mount (eMc) and links, read by servod and
/// viper-sim alike, so that both carry the same camera.
pub const PANDA_MOUNT: &str = "robots/panda/servod.toml";
/// The Panda's "ready" pose, rad: the camera on the flange looks down at
/// the target in front of the arm, every joint well inside its limits.
pub const PANDA_READY_Q0: &str = "0,-0.785,0,-2.356,0,1.571,0.785";

/// A shipped file (`robots/…`): in the source tree servoctl was built
/// from, else beside the servoctl binary.
pub fn shipped_file(relative: &str) -> Result<PathBuf> {
    let built = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(relative);
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join(relative)));
    [Some(built.clone()), beside.clone()]
        .into_iter()
        .flatten()
        .find(|p| p.is_file())
        .ok_or_else(|| {
            Refused::local(format!(
                "--robot panda: {relative} is neither at {} nor at {}: give --robot urdf:FILE --base {PANDA_BASE} --tip {PANDA_TIP}",
                built.display(),
                beside.map_or_else(|| "(no executable path)".into(), |p| p.display().to_string()),
            ))
            .into()
        })
}

/// The shipped Panda URDF.
pub fn panda_urdf() -> Result<PathBuf> {
    shipped_file(PANDA_URDF)
}

/// What `--robot`, `--base`, `--tip` give the two processes.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RobotArgs {
    /// Arguments for both servod and viper-sim.
    pub both: Vec<String>,
    /// Arguments for viper-sim only (the start pose).
    pub plant: Vec<String>,
    /// A configuration file both read (the shipped camera mount), unless
    /// the user gives their own (`--config`, `--plant-config`).
    pub mount: Option<PathBuf>,
}

/// `--robot`, `--base`, `--tip` → the arguments of both processes.
pub fn robot_args(robot: &str, base: Option<&str>, tip: Option<&str>) -> Result<RobotArgs> {
    let no_links = |name: &str| -> Result<()> {
        if base.is_some() || tip.is_some() {
            return Err(Refused::local(format!(
                "--robot {name} has its links built in: --base and --tip go with --robot urdf:FILE"
            ))
            .into());
        }
        Ok(())
    };
    let urdf = |spec: String, base: &str, tip: &str| {
        ["--robot", &spec, "--base", base, "--tip", tip]
            .map(str::to_string)
            .to_vec()
    };
    match robot {
        "viper850" => no_links(robot).map(|()| RobotArgs::default()),
        "panda" => {
            no_links(robot)?;
            let spec = format!("urdf:{}", panda_urdf()?.display());
            Ok(RobotArgs {
                both: urdf(spec, PANDA_BASE, PANDA_TIP),
                plant: vec!["--q0".to_string(), PANDA_READY_Q0.to_string()],
                mount: Some(shipped_file(PANDA_MOUNT)?),
            })
        }
        spec if spec.starts_with("urdf:") && spec.len() > "urdf:".len() => match (base, tip) {
            (Some(b), Some(t)) => Ok(RobotArgs {
                both: urdf(spec.to_string(), b, t),
                ..RobotArgs::default()
            }),
            _ => Err(
                Refused::local(format!("--robot {spec} needs --base LINK and --tip LINK")).into(),
            ),
        },
        other => Err(Refused::local(format!(
            "--robot {other:?}: use viper850, panda or urdf:FILE (with --base and --tip)"
        ))
        .into()),
    }
}

/// Validates the demo arguments into a plan.
pub fn plan(args: &crate::cli::DemoArgs) -> Result<DemoPlan> {
    let within = |v: f64, flag: &str, (min, max): (f64, f64), unit: &str| {
        if v.is_finite() && v > min && v <= max {
            Ok(v)
        } else {
            Err(Refused::local(format!(
                "{flag} must be in ({min}, {max}] {unit}, got {v}"
            )))
        }
    };
    let timeout_s = within(args.timeout_s, "--timeout-s", (0.0, MAX_TIMEOUT_S), "s")?;
    let threshold_px = within(
        args.threshold_px,
        "--threshold-px",
        (0.0, MAX_THRESHOLD_PX),
        "px",
    )?;
    if !(args.settle_ms.is_finite() && (0.0..=MAX_SETTLE_MS).contains(&args.settle_ms)) {
        return Err(Refused::local(format!(
            "--settle-ms must be in [0, {MAX_SETTLE_MS}] ms, got {}",
            args.settle_ms
        ))
        .into());
    }
    for (path, flag) in [
        (&args.config, "--config"),
        (&args.plant_config, "--plant-config"),
        (&args.binaries.servod, "--servod"),
        (&args.binaries.viper_sim, "--viper-sim"),
        (&args.log_dir, "--log-dir"),
    ] {
        if let Some(p) = path {
            crate::args::check_path(p, flag)?;
        }
    }
    let target = match &args.target {
        None => DEFAULT_TARGET,
        Some(v) => crate::args::pose_from_user(&v[..3], &v[3..], "--target")?,
    };
    crate::args::check_scheme(&args.scheme, "--scheme")?;
    let franka_sim = args.robot == crate::demo_franka::ROBOT;
    let robot = if franka_sim {
        RobotArgs::default()
    } else {
        robot_args(&args.robot, args.base.as_deref(), args.tip.as_deref())?
    };
    for (file, flag) in [
        (&args.config, "--config"),
        (&args.plant_config, "--plant-config"),
    ] {
        if let Some(f) = file {
            if !f.is_file() {
                return Err(Refused::local(format!("{flag} {}: no such file", f.display())).into());
            }
        }
    }
    crate::privilege::spawn_allowed("demo")?;
    if args.binaries.servod.is_none() && args.binaries.viper_sim.is_none() {
        let extra: &[&str] = if franka_sim {
            &["franka_plant", "virtual_camera"]
        } else {
            &[]
        };
        build_siblings_under_cargo(extra)?;
    }
    let (servod, viper_sim) = resolve_binaries(&args.binaries)?;
    let (log_dir, log_dir_is_temporary) = children::log_dir(args.log_dir.as_deref(), "demo")?;
    let vision = match args.camera.as_str() {
        "rendered" => Some(crate::demo_camera::vision_binary()?),
        _ => None,
    };
    let franka = if franka_sim {
        Some(crate::demo_franka::plan()?)
    } else {
        None
    };
    let mut plant_extra = robot.plant;
    plant_extra.extend(camera_timing_args(args)?);
    Ok(DemoPlan {
        franka,
        scheme: args.scheme.clone(),
        servod,
        viper_sim,
        // The shipped mount where the user gives no file of their own.
        config: args.config.clone().or_else(|| robot.mount.clone()),
        plant_config: args.plant_config.clone().or_else(|| robot.mount.clone()),
        target,
        timeout: Duration::from_secs_f64(timeout_s),
        threshold_px,
        settle: Duration::from_secs_f64(args.settle_ms * 1e-3),
        robot_args: robot.both,
        plant_extra,
        log_dir,
        log_dir_is_temporary,
        vision,
    })
}

/// viper-sim's `--camera-rate-hz` / `--camera-latency-ms` from the demo's
/// flags, checked here so that a bad value is named before anything starts.
fn camera_timing_args(args: &crate::cli::DemoArgs) -> Result<Vec<String>> {
    let mut out = Vec::new();
    if args.camera_rate_hz.is_none() && args.camera_latency_ms.is_none() {
        return Ok(out);
    }
    if args.camera != "none" || args.robot == crate::demo_franka::ROBOT {
        return Err(Refused::local(
            "--camera-rate-hz / --camera-latency-ms apply to viper-sim's exact features: \
             use them with --camera none and a viper-sim robot",
        )
        .into());
    }
    if let Some(hz) = args.camera_rate_hz {
        if !(hz.is_finite() && hz > 0.0 && hz <= 1000.0) {
            return Err(Refused::local(format!(
                "--camera-rate-hz {hz}: give a rate in (0, 1000] Hz"
            ))
            .into());
        }
        out.extend(["--camera-rate-hz".to_string(), hz.to_string()]);
    }
    if let Some(ms) = args.camera_latency_ms {
        if !(ms.is_finite() && (0.0..=1000.0).contains(&ms)) {
            return Err(Refused::local(format!(
                "--camera-latency-ms {ms}: give a delay in [0, 1000] ms"
            ))
            .into());
        }
        out.extend(["--camera-latency-ms".to_string(), ms.to_string()]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn demo_args(flags: &[&str]) -> crate::cli::DemoArgs {
        use clap::Parser;
        let cli = crate::cli::Cli::try_parse_from([&["servoctl", "demo"], flags].concat())
            .expect("parses");
        match cli.command {
            crate::cli::Command::Demo(a) => a,
            _ => panic!("a demo command"),
        }
    }

    #[test]
    fn the_camera_rate_and_latency_pass_through_to_viper_sim_and_bad_values_are_named() {
        let a = demo_args(&["--camera-rate-hz", "30", "--camera-latency-ms", "40"]);
        assert_eq!(
            camera_timing_args(&a).expect("valid"),
            ["--camera-rate-hz", "30", "--camera-latency-ms", "40"],
            "both flags reach viper-sim"
        );
        let none = demo_args(&[]);
        assert!(
            camera_timing_args(&none).expect("valid").is_empty(),
            "absent: none"
        );
        for (flags, named) in [
            (&["--camera-rate-hz", "0"][..], "--camera-rate-hz"),
            (&["--camera-latency-ms", "2000"][..], "--camera-latency-ms"),
            (
                &["--camera-rate-hz", "30", "--camera", "rendered"][..],
                "--camera none",
            ),
        ] {
            let e = camera_timing_args(&demo_args(flags)).expect_err("refused");
            assert!(e.to_string().contains(named), "{flags:?}: {e}");
        }
    }

    #[test]
    fn convergence_needs_the_error_below_threshold_for_the_whole_window() {
        let mut d = ConvergenceDetector::new(0.5, Duration::from_millis(200));
        assert_eq!(d.feed(0, 0.4), None, "window just opened");
        assert_eq!(d.feed(199 * MS, 0.4), None, "199 ms is not enough");
        assert_eq!(
            d.feed(200 * MS, 0.4),
            Some(0),
            "200 ms below: converged since t = 0"
        );
    }

    #[test]
    fn one_sample_above_threshold_restarts_the_window() {
        let mut d = ConvergenceDetector::new(0.5, Duration::from_millis(200));
        d.feed(0, 0.1);
        d.feed(100 * MS, 0.6);
        assert_eq!(d.feed(250 * MS, 0.1), None, "window restarted at 250 ms");
        assert_eq!(d.feed(450 * MS, 0.1), Some(250 * MS), "settled from 250 ms");
    }

    #[test]
    fn a_nan_error_never_counts_as_converged() {
        let mut d = ConvergenceDetector::new(0.5, Duration::ZERO);
        assert_eq!(
            d.feed(0, f64::NAN),
            None,
            "NaN (fault) is not below threshold"
        );
        assert_eq!(
            d.feed(MS, 0.49),
            Some(MS),
            "with no settle time one sample suffices"
        );
    }

    #[test]
    fn demo_robots_become_the_same_robot_flags_for_both_processes() {
        let panda = robot_args("panda", None, None).expect("the Panda is shipped");
        let both = &panda.both;
        assert_eq!(both[0], "--robot");
        assert!(
            both[1].starts_with("urdf:") && both[1].ends_with(PANDA_URDF),
            "{both:?}"
        );
        assert_eq!(both[2..], ["--base", PANDA_BASE, "--tip", PANDA_TIP]);
        assert_eq!(
            panda.plant,
            ["--q0", PANDA_READY_Q0],
            "the Panda starts ready"
        );
        assert!(
            panda
                .mount
                .as_ref()
                .is_some_and(|m| m.ends_with(PANDA_MOUNT)),
            "both processes read the shipped camera mount: {:?}",
            panda.mount
        );
        let viper = robot_args("viper850", None, None).expect("built in");
        assert_eq!(
            viper,
            RobotArgs::default(),
            "the Viper is the processes' default"
        );
        assert!(
            robot_args("urdf:arm.urdf", Some("base"), None).is_err(),
            "needs --tip"
        );
        assert!(
            robot_args("panda", Some("x"), None).is_err(),
            "links are built in"
        );
        assert!(robot_args("kuka", None, None).is_err(), "unknown robot");
    }

    #[test]
    fn the_shipped_panda_mount_is_the_mujoco_plants_and_both_processes_read_it() {
        let mount = shipped_file(PANDA_MOUNT).expect("shipped");
        let servod = daemon::config::load(&mount).expect("servod reads it");
        let plant = sim_plant::PlantConfig::load(&mount).expect("viper-sim reads it");
        let e_t = servod.camera.e_t_c_m.expect("a camera translation");
        let e_tu = servod.camera.e_thetau_c_rad.expect("a camera rotation");
        assert_eq!(plant.camera.e_t_c_m, e_t, "viper-sim mounts the same eMc");
        assert_eq!(plant.camera.e_thetau_c_rad, e_tu, "and the same rotation");
        assert_eq!(plant.tip_link.as_deref(), Some(PANDA_TIP), "on the flange");
        let mujoco =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../plants/mujoco/servod-panda.toml");
        let m = daemon::config::load(&mujoco).expect("the MuJoCo plant's servod config");
        assert_eq!(
            (m.camera.e_t_c_m, m.camera.e_thetau_c_rad),
            (Some(e_t), Some(e_tu)),
            "the MuJoCo plant's camera mount is the same"
        );
    }
}
