//! `servoctl bench`: how well the 1 kHz loop holds its period, measured on
//! the real processes.
//!
//! It starts `viper-sim` and `servod` in real-time mode on a private
//! namespace `bench-<pid>` (or attaches to a running pair with `--attach`),
//! waits until the loop is healthy, warms up, then opens a window of
//! `--duration` seconds in which it reads every telemetry record and every
//! command, while a bare 1 ms loop in this process (`floor`) measures the
//! machine's own timer jitter with the same real-time options. When the
//! window closes it stops the plant, reads the plant's end-to-end latency
//! histogram (`viper-sim --latency-out`), and reports — a table, or one JSON
//! document (`report::BenchReport`) with `--json`:
//!
//! - end-to-end latency (plant stamps a sample → plant receives the command
//!   computed from it), tick compute time, whole-tick time, wake-up jitter,
//!   period, each as count, mean, p50, p90, p99, p99.9, max (HDR histograms);
//! - rate (mean Hz from the telemetry stamps), missed deadlines, skipped /
//!   reused / stale samples, dropped telemetry;
//! - the machine (CPU, cores, kernel) and the real-time options granted;
//! - baselines: the bare loop's jitter and servod's / the bare loop's ratio;
//!   with `--compare-svd` the classic law timed with faer and with nalgebra.
//!
//! `--csv DIR` writes the histograms, `--plot FILE.png` draws them.
//! Module map: `rig` (what the children are started with; they run under
//! `client::children`), `collect` (streams → figures), `floor` (bare loop),
//! `svd` (compare-svd), `stats` (HDR summaries, CSV), `plot`, `machine`,
//! `report` (JSON struct, table, warnings).

mod breakdown;
mod collect;
mod floor;
mod machine;
mod plot;
mod report;
mod rig;
mod stats;
mod svd;

use anyhow::{anyhow, Context, Result};
use clap::Args;
use client::binaries::PairBinaries;
use client::children::{self, Children};
use client::interrupt::check_interrupt;
use client::rpc::{self, Refused, Session};
use collect::{Collector, Sub};
use daemon::rt::clock::{now_ns, WaitStrategy};
use daemon::rt::options::RtOptions;
use machine::{Machine, RtState};
use report::{
    round3, Baselines, BenchConfig, BenchReport, FloorReport, MachineReport, PlantFigures,
    RateReport, SampleReport, TelemetryReport, WarningInputs, SCHEMA,
};
use rig::RtArgs;
use servo::task::TaskKind;
use shm_types::{
    ControlRequest, FixedText, JointState, JointVelocityCommand, RequestCode, SensorSample,
    Telemetry, MAX_POINTS,
};
use stats::{ratio, Distribution, Named};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long the pair gets to come up and become healthy.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(15);
/// Poll period of the readers (buffers: telemetry 16, commands 4 samples).
const POLL: Duration = Duration::from_millis(1);
/// Longest window accepted, s.
const MAX_DURATION_S: f64 = 3600.0;
/// Period of the bare loop (the daemon's default period), ns.
const FLOOR_PERIOD_NS: u64 = 1_000_000;

const EXAMPLES: &str = "\
Examples:
  servoctl bench
  servoctl bench --duration 60 --json > bench.json
  servoctl bench --scheme fusion --points 12
  servoctl bench --task pbvs --compare-svd
  servoctl bench --rt-priority 80 --cpu 1 --lock-memory --spin-us 50
  servoctl bench --csv hist/ --plot latency.png
  servoctl bench --timing locked --spin --rt-priority 80 --lock-memory
  servoctl bench --apply tick --timing clock
  servoctl --namespace rig1 bench --attach --duration 30

The pair is started on a private namespace (bench-<pid>-<mode>) once per
timing mode (--timing, --spin), one mode after the other, unless --attach is
given, which measures the servod / viper-sim already running on --namespace.";

/// Options of `servoctl bench`.
#[derive(Debug, Clone, Args)]
#[command(after_help = EXAMPLES)]
pub struct BenchArgs {
    /// Length of the measurement window, s (after the warm-up).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub duration: f64,
    /// Warm-up between the loop becoming healthy and the window, s.
    #[arg(long, default_value_t = 1.0, value_name = "S")]
    pub warmup: f64,
    /// Scheme to measure [default: classic; with --attach: the running one].
    #[arg(long)]
    pub scheme: Option<String>,
    /// Main task: ibvs (2 features per point) or pbvs (6 features).
    #[arg(long, default_value = "ibvs")]
    pub task: String,
    /// Target points of the plant (IBVS: 2N features): 4 = the square, a
    /// grid when N = rows × cols, a ring otherwise; 1..=16 [default: 4].
    #[arg(long, value_name = "N")]
    pub points: Option<usize>,
    /// Measure the servod / viper-sim already running on --namespace.
    #[arg(long)]
    pub attach: bool,
    /// SCHED_FIFO priority for servod, viper-sim and the bare loop (1..=99).
    #[arg(long, value_name = "N")]
    pub rt_priority: Option<i32>,
    /// Pin servod, viper-sim and the bare loop to this CPU.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// mlockall and pre-fault memory in servod, viper-sim and servoctl.
    #[arg(long)]
    pub lock_memory: bool,
    /// Sleep until this many µs before each deadline, then spin (all loops).
    #[arg(long, value_name = "US")]
    pub spin_us: Option<u64>,
    /// Also time the classic law with faer's SVD and with nalgebra's, on
    /// inputs recorded during the run.
    #[arg(long)]
    pub compare_svd: bool,
    /// Timing modes of servod to measure, one after the other, each with a
    /// pair and a window of its own: clock, locked, locked-hybrid (both
    /// sides spin briefly around the instant the other's message is due),
    /// locked-spin.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "clock,locked,locked-hybrid"
    )]
    pub timing: Vec<String>,
    /// Also measure the locked loop busy-polling its subscriber instead of
    /// waiting for the plant's event (locked-spin; burns a core).
    #[arg(long)]
    pub spin: bool,
    /// When viper-sim applies a command: arrival, latch:US or tick.
    #[arg(long, default_value = "arrival", value_name = "WHEN")]
    pub apply: String,
    /// Write every histogram as CSV into DIR (plus summary.csv).
    #[arg(long, value_name = "DIR")]
    pub csv: Option<PathBuf>,
    /// Draw the latency distributions (percentile curves) into FILE.png.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    // --servod, --viper-sim
    #[command(flatten)]
    pub binaries: PairBinaries,
    /// Directory for the children's logs and the plant's report (default: a
    /// temporary directory, removed after a successful run).
    #[arg(long, value_name = "DIR")]
    pub log_dir: Option<PathBuf>,
}

/// Validated options.
#[derive(Debug, Clone)]
pub struct BenchPlan {
    pub args: BenchArgs,
    /// Timing modes to measure, in order (empty with --attach: as running).
    pub modes: Vec<&'static str>,
    pub kind: TaskKind,
    pub rt: RtArgs,
    pub servod: PathBuf,
    pub viper_sim: PathBuf,
}

/// Checks the arguments before anything starts.
pub fn plan(args: &BenchArgs) -> Result<BenchPlan> {
    let bad = |m: String| -> anyhow::Error { Refused::local(m).into() };
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= MAX_DURATION_S) {
        return Err(bad(format!(
            "--duration must be in (0, {MAX_DURATION_S}] s, got {}",
            args.duration
        )));
    }
    if !(args.warmup.is_finite() && args.warmup >= 0.0 && args.warmup <= 60.0) {
        return Err(bad(format!(
            "--warmup must be in [0, 60] s, got {}",
            args.warmup
        )));
    }
    let kind = TaskKind::parse(&args.task).ok_or_else(|| {
        bad(format!(
            "--task {}: use {}",
            client::args::shorten(&args.task),
            TaskKind::NAMES.join(" or ")
        ))
    })?;
    if let Some(n) = args.points {
        if !(1..=MAX_POINTS).contains(&n) {
            return Err(bad(format!(
                "--points must be in 1..={MAX_POINTS}, got {n}"
            )));
        }
        if args.attach {
            return Err(bad(
                "--points sets the plant's target, which --attach cannot change: drop one of them"
                    .into(),
            ));
        }
    }
    if let Some(s) = &args.scheme {
        client::args::check_scheme(s, "--scheme")?;
    }
    for (path, flag) in [
        (&args.csv, "--csv"),
        (&args.plot, "--plot"),
        (&args.binaries.servod, "--servod"),
        (&args.binaries.viper_sim, "--viper-sim"),
        (&args.log_dir, "--log-dir"),
    ] {
        if let Some(p) = path {
            client::args::check_path(p, flag)?;
        }
    }
    if let Some(us) = args.spin_us {
        if us >= 1000 {
            return Err(bad(format!(
                "--spin-us must be shorter than the 1000 µs period, got {us}"
            )));
        }
    }
    let modes = timing_modes(args).map_err(bad)?;
    sim_plant::apply::Apply::parse(&args.apply).map_err(|e| bad(format!("--apply {e}")))?;
    if let Some(p) = args.rt_priority {
        if !(1..=99).contains(&p) {
            return Err(bad(format!("--rt-priority must be in 1..=99, got {p}")));
        }
    }
    let (servod, viper_sim) = if args.attach {
        (PathBuf::new(), PathBuf::new())
    } else {
        client::privilege::spawn_allowed("bench")?;
        client::binaries::resolve_binaries(&args.binaries)?
    };
    Ok(BenchPlan {
        args: args.clone(),
        modes,
        kind,
        rt: RtArgs {
            priority: args.rt_priority,
            cpu: args.cpu,
            lock_memory: args.lock_memory,
            spin_us: args.spin_us,
        },
        servod,
        viper_sim,
    })
}

/// The timing modes asked for: `--timing`, plus locked-spin with `--spin`.
fn timing_modes(args: &BenchArgs) -> Result<Vec<&'static str>, String> {
    if args.attach {
        return Ok(Vec::new());
    }
    let mut modes = Vec::new();
    let asked = args.timing.iter().map(String::as_str);
    for m in asked.chain(args.spin.then_some("locked-spin")) {
        let known = MODES
            .into_iter()
            .find(|k| *k == m)
            .ok_or_else(|| format!("--timing {m:?}: use one of {}", MODES.join(", ")))?;
        if !modes.contains(&known) {
            modes.push(known);
        }
    }
    if modes.is_empty() {
        return Err(format!(
            "--timing names no mode: use one of {}",
            MODES.join(", ")
        ));
    }
    Ok(modes)
}

/// The timing modes `--timing` accepts.
const MODES: [&str; 4] = ["clock", "locked", "locked-hybrid", "locked-spin"];

/// How long viper-sim busy-polls for servod's answer after each publication
/// in `locked-hybrid`, µs: above the answer's p99 on the 2-core VM
/// (BENCHMARKS.md), so that the event wake-up is the exception.
const HYBRID_COMMAND_SPIN_US: &str = "100";

/// servod's flags for a timing mode.
fn timing_flags(mode: &str) -> [&'static str; 4] {
    match mode {
        "clock" => ["--timing", "clock", "--sample-wait", "event"],
        "locked-spin" => ["--timing", "locked", "--sample-wait", "spin"],
        "locked-hybrid" => ["--timing", "locked", "--sample-wait", "hybrid"],
        _ => ["--timing", "locked", "--sample-wait", "event"],
    }
}

/// viper-sim's flags for a timing mode (how it waits for the command).
fn plant_wait_flags(mode: &str) -> Vec<String> {
    match mode {
        "locked-hybrid" => vec!["--command-spin-us".into(), HYBRID_COMMAND_SPIN_US.into()],
        _ => Vec::new(),
    }
}

/// The streams read during the run.
struct Readers {
    telemetry: client::telemetry::Reader<Telemetry>,
    commands: Sub<JointVelocityCommand>,
    joint: Option<Sub<JointState>>,
    sensor: Option<Sub<SensorSample>>,
}

impl Readers {
    /// Drains every reader into `c` (or just drains, when `c` is `None`);
    /// returns the newest telemetry record seen.
    fn drain(&mut self, mut c: Option<&mut Collector>) -> Result<Option<Telemetry>> {
        let mut newest = None;
        while let Some(t) = self.telemetry.next()? {
            if let Some(c) = c.as_deref_mut() {
                c.on_telemetry(&t);
            }
            newest = Some(t);
        }
        while let Some(cmd) = self.commands.next()? {
            if let Some(c) = c.as_deref_mut() {
                c.on_command(&cmd);
            }
        }
        if let Some(j) = &self.joint {
            while let Some(s) = j.next()? {
                if let Some(c) = c.as_deref_mut() {
                    c.on_joint(&s);
                }
            }
        }
        if let Some(sensor) = &self.sensor {
            while let Some(s) = sensor.next()? {
                if let Some(c) = c.as_deref_mut() {
                    c.on_sensor(&s);
                }
            }
        }
        Ok(newest)
    }
}

/// Retries `open` until it succeeds or `STARTUP_TIMEOUT` passes.
fn open_when_ready<T>(
    what: &str,
    rig: &mut Children,
    started: Instant,
    mut open: impl FnMut() -> Result<T>,
) -> Result<T> {
    loop {
        match open() {
            Ok(v) => return Ok(v),
            Err(e) if started.elapsed() < STARTUP_TIMEOUT => {
                rig.check_alive()?;
                check_interrupt()?;
                tracing::debug!("{what} not ready: {e:#}");
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => return Err(e.context(format!("{what} did not come up"))),
        }
    }
}

/// Progress on stderr, only on a terminal.
struct Progress {
    tty: bool,
    last: Option<Instant>,
}

impl Progress {
    fn update(&mut self, elapsed_s: f64, total_s: f64) {
        if !self.tty
            || self
                .last
                .is_some_and(|l| l.elapsed() < Duration::from_millis(250))
        {
            return;
        }
        self.last = Some(Instant::now());
        eprint!("\r\x1b[Kbench: {elapsed_s:5.1} / {total_s:.1} s");
        let _ = std::io::stderr().flush();
    }

    fn finish(&self) {
        if self.tty && self.last.is_some() {
            eprint!("\r\x1b[K");
        }
    }
}

/// What the window produced, before the report is assembled.
struct Measured {
    collector: Collector,
    floor: floor::Floor,
    status: shm_types::StatusSnapshot,
    plant: Option<sim_plant::run::PlantRunReport>,
    scheme: String,
    n_points: usize,
}

/// Format tag of the JSON document (one report per timing mode).
pub const DOCUMENT_SCHEMA: &str = "servoctl-bench/2";

/// The `--json` document: one report per timing mode, in the order measured.
#[derive(Debug, serde::Serialize)]
struct BenchDocument {
    schema: &'static str,
    modes: Vec<BenchReport>,
}

/// Runs the benchmark and prints its report (text or JSON).
pub fn run(plan: &BenchPlan, namespace: &str, json: bool) -> Result<()> {
    let modes: Vec<Option<&str>> = if plan.modes.is_empty() {
        vec![None]
    } else {
        plan.modes.iter().map(|m| Some(*m)).collect()
    };
    let several = modes.len() > 1;
    let mut reports = Vec::new();
    for mode in modes {
        check_interrupt()?;
        reports.push(run_mode(plan, namespace, mode, several)?);
    }
    let mut out = std::io::stdout().lock();
    if json {
        let doc = BenchDocument {
            schema: DOCUMENT_SCHEMA,
            modes: reports,
        };
        serde_json::to_writer_pretty(&mut out, &doc)?;
        writeln!(out)?;
        return Ok(());
    }
    for r in &reports {
        out.write_all(r.text().as_bytes())?;
        writeln!(out)?;
    }
    let breakdowns: Vec<_> = reports.iter().map(|r| &r.latency).collect();
    writeln!(
        out,
        "latency decomposed (plant applies commands: {}):",
        breakdowns[0].apply.as_deref().unwrap_or("as running")
    )?;
    out.write_all(breakdown::side_by_side(&breakdowns).as_bytes())?;
    Ok(())
}

/// `path` with `-<mode>` before its extension (one file per mode).
fn per_mode(path: &std::path::Path, mode: Option<&str>, several: bool) -> PathBuf {
    match mode {
        Some(m) if several => {
            let stem = path.file_stem().map_or("".into(), |s| s.to_string_lossy());
            let ext = path
                .extension()
                .map_or(String::new(), |e| format!(".{}", e.to_string_lossy()));
            path.with_file_name(format!("{stem}-{m}{ext}"))
        }
        _ => path.to_path_buf(),
    }
}

/// Measures one timing mode (`None`: the attached pair as it runs) and
/// writes its CSV files and plot.
fn run_mode(
    plan: &BenchPlan,
    namespace: &str,
    mode: Option<&str>,
    several: bool,
) -> Result<BenchReport> {
    let a = &plan.args;
    let ns = match (a.attach, mode) {
        (true, _) | (false, None) => namespace.to_string(),
        (false, Some(m)) => format!("bench-{}-{m}", std::process::id()),
    };
    let (root, temporary) = children::log_dir(a.log_dir.as_deref(), "bench")?;
    // One subfolder per mode, inside the private folder (never a sibling).
    let log_dir = match mode {
        Some(m) if several => root.join(m),
        _ => root.clone(),
    };
    std::fs::create_dir_all(&log_dir)
        .with_context(|| format!("cannot create the log directory {}", log_dir.display()))?;
    let mut rig = Children::new(rig::STOP_GRACE);
    let measured = measure(plan, mode, &ns, &log_dir, &mut rig);
    rig.stop_all();
    let measured = match measured {
        Ok(m) => m,
        Err(e) => {
            if !a.attach {
                eprintln!("servoctl bench: logs kept in {}", log_dir.display());
            }
            return Err(e);
        }
    };
    if temporary {
        let _ = std::fs::remove_dir_all(&root);
    }
    let compare = if a.compare_svd {
        Some(svd::compare(&measured.collector.pairs, plan.kind)?)
    } else {
        None
    };
    let mut measured = measured;
    let (report, e2e) = assemble(plan, &ns, &mut measured, compare.as_ref());
    let mut report = report;
    let col = &measured.collector;
    let hists = [
        Named::new("end_to_end_latency", "end-to-end latency", &e2e),
        Named::new("tick", "whole tick", &col.tick),
        Named::new("compute", "tick compute", &col.compute),
        Named::new("wake_jitter", "wake-up jitter (servod)", &col.wake_jitter),
        Named::new(
            "bare_loop_wake_jitter",
            "wake-up jitter (bare loop)",
            &measured.floor.wake_jitter,
        ),
        Named::new("period", "period", &col.period),
        Named::new(
            "sample_to_read",
            "sample → servod read",
            &col.stages.sample_to_read,
        ),
        Named::new(
            "read_to_publish",
            "read → command published",
            &col.stages.read_to_publish,
        ),
    ];
    if let Some(dir) = &a.csv {
        let mut all = hists.to_vec();
        if let Some(c) = &compare {
            all.push(Named::new("compare_svd_faer", "classic, faer SVD", &c.faer));
            all.push(Named::new(
                "compare_svd_nalgebra",
                "classic, nalgebra SVD",
                &c.nalgebra,
            ));
        }
        stats::write_csv(&per_mode(dir, mode, several), &all)?;
    }
    if let Some(path) = &a.plot {
        let title = format!(
            "servod {} {} {} — {:.0} s on {}",
            report.config.scheme,
            report.config.task,
            report.latency.timing,
            a.duration,
            report.machine.machine.cpu_model
        );
        // Periods sit near 1 ms and would flatten the latency curves: not drawn.
        if let Some(w) = plot::draw(&per_mode(path, mode, several), &title, &hists[..5])? {
            report.warnings.push(w);
        }
    }
    Ok(report)
}

/// Starts (or finds) the pair, runs the window, stops the plant.
fn measure(
    plan: &BenchPlan,
    mode: Option<&str>,
    ns: &str,
    log_dir: &std::path::Path,
    rig: &mut Children,
) -> Result<Measured> {
    let a = &plan.args;
    let started = Instant::now();
    let plant_report = log_dir.join("viper-sim-run.json");
    if !a.attach {
        let _ = std::fs::remove_file(&plant_report);
        let plant_toml = log_dir.join("viper-sim.toml");
        std::fs::write(&plant_toml, rig::plant_config(a.points).to_toml())
            .with_context(|| format!("cannot write {}", plant_toml.display()))?;
        let scheme = a.scheme.clone().unwrap_or_else(|| "classic".into());
        let mut servod_args: Vec<String> = [
            "--namespace",
            ns,
            "--scheme",
            &scheme,
            "--task",
            &a.task,
            "--log-level",
            "warn",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        servod_args.extend(timing_flags(mode.unwrap_or("locked")).map(String::from));
        servod_args.extend(plan.rt.flags());
        rig.spawn(
            "servod",
            &plan.servod,
            &servod_args,
            log_dir.join("servod.log"),
        )?;
        let mut plant_args: Vec<String> = vec![
            "--namespace".into(),
            ns.into(),
            "--config".into(),
            plant_toml.display().to_string(),
            "--latency-out".into(),
            plant_report.display().to_string(),
            "--log-level".into(),
            "warn".into(),
            "--apply".into(),
            a.apply.clone(),
        ];
        plant_args.extend(plant_wait_flags(mode.unwrap_or("locked")));
        plant_args.extend(plan.rt.flags());
        rig.spawn(
            "viper-sim",
            &plan.viper_sim,
            &plant_args,
            log_dir.join("viper-sim.log"),
        )?;
    }
    let session = Session::open(ns)?;
    let control = session.control()?;
    wait_for_status(&control, rig, started, a.attach)?;
    if a.attach {
        if let Some(s) = &a.scheme {
            let mut request = ControlRequest::new(RequestCode::Switch);
            request.name = FixedText::new(s);
            control.request(request)?;
        }
    }
    let names = session.names.clone();
    let keep_streams = a.attach;
    let keep_pairs = a.compare_svd;
    let mut readers = Readers {
        telemetry: open_when_ready("servod telemetry", rig, started, || {
            client::telemetry::open_telemetry(&session)
        })?,
        commands: open_when_ready("servod commands", rig, started, || {
            Sub::open(&session, &names.joint_velocity)
        })?,
        joint: None,
        sensor: None,
    };
    if keep_streams || keep_pairs {
        readers.joint = Some(open_when_ready(
            "viper-sim joint state",
            rig,
            started,
            || Sub::open(&session, &names.joint_state),
        )?);
    }
    if keep_pairs {
        readers.sensor = Some(open_when_ready("viper-sim sensor", rig, started, || {
            Sub::open(&session, &names.sensor)
        })?);
    }
    let newest = wait_healthy(&mut readers, rig, started)?;
    let warmup_end = Instant::now() + Duration::from_secs_f64(a.warmup);
    while Instant::now() < warmup_end {
        readers.drain(None)?;
        rig.check_alive()?;
        check_interrupt()?;
        std::thread::sleep(POLL);
    }
    // The window opens: the plant restarts its statistics, the bare loop starts.
    if !a.attach {
        rig.signal("viper-sim", libc::SIGUSR1)?;
    }
    let start_ns = now_ns();
    let end_ns = start_ns + (a.duration * 1e9) as u64;
    let floor_thread = floor::spawn(
        RtOptions {
            priority: plan.rt.priority,
            cpu: plan.rt.cpu,
            lock_memory: plan.rt.lock_memory,
        },
        match plan.rt.spin_us {
            None | Some(0) => WaitStrategy::Sleep,
            Some(us) => WaitStrategy::SleepThenSpin { spin_ns: us * 1000 },
        },
        FLOOR_PERIOD_NS,
        start_ns,
        end_ns,
    )
    .context("cannot start the bare-loop thread")?;
    let mut collector = Collector::new(start_ns, end_ns, keep_streams, keep_pairs);
    let mut progress = Progress {
        tty: std::io::stderr().is_terminal(),
        last: None,
    };
    let mut last = newest;
    let mut last_check = Instant::now();
    let mut last_record = Instant::now();
    let loop_result: Result<()> = (|| loop {
        if let Some(t) = readers.drain(Some(&mut collector))? {
            last = t;
            last_record = Instant::now();
        }
        let now = now_ns();
        if now >= end_ns + 20_000_000 {
            return Ok(());
        }
        if last_check.elapsed() >= Duration::from_millis(100) {
            last_check = Instant::now();
            rig.check_alive()?;
            check_interrupt()?;
            if last_record.elapsed() >= client::telemetry::STALL_TIMEOUT {
                return Err(anyhow!(
                    "servod on namespace {ns} stopped publishing telemetry for {} s",
                    client::telemetry::STALL_TIMEOUT.as_secs()
                ));
            }
        }
        progress.update(now.saturating_sub(start_ns) as f64 * 1e-9, a.duration);
        std::thread::sleep(POLL);
    })();
    progress.finish();
    let floor = floor_thread
        .join()
        .map_err(|_| anyhow!("the bare-loop thread panicked"))?;
    loop_result?;
    let status = control.status()?;
    let plant = if a.attach {
        None
    } else {
        // The plant stops first: the daemon's final zero-velocity commands
        // would otherwise be counted as (late) answers.
        match rig.stop("viper-sim") {
            Some(s) if s.success() => {}
            other => {
                return Err(anyhow!(
                    "viper-sim did not stop cleanly ({other:?}); see {}",
                    log_dir.join("viper-sim.log").display()
                ))
            }
        }
        rig.stop("servod");
        Some(rig::read_plant_report(&plant_report)?)
    };
    Ok(Measured {
        collector,
        floor,
        status,
        plant,
        scheme: last.scheme.as_str().unwrap_or("?").to_string(),
        n_points: last.n_points as usize,
    })
}

/// Polls `Status` until servod answers.
fn wait_for_status(
    control: &rpc::ControlClient,
    rig: &mut Children,
    started: Instant,
    attach: bool,
) -> Result<()> {
    loop {
        rig.check_alive()?;
        check_interrupt()?;
        let error = match control.call(
            ControlRequest::new(RequestCode::Status),
            rpc::RESPONSE_TIMEOUT,
        ) {
            Ok(response) => {
                rpc::check(&response)?;
                return Ok(());
            }
            Err(e) => e,
        };
        if attach || started.elapsed() >= STARTUP_TIMEOUT {
            return Err(error);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits for a telemetry record without fault (the loop is servoing).
fn wait_healthy(readers: &mut Readers, rig: &mut Children, started: Instant) -> Result<Telemetry> {
    let mut last_fault = None;
    loop {
        if let Some(t) = readers.drain(None)? {
            if t.fault == 0 {
                return Ok(t);
            }
            last_fault = Some(t.fault);
        }
        if started.elapsed() >= STARTUP_TIMEOUT {
            return Err(anyhow!(
                "servod did not become healthy within {} s (last fault: {})",
                STARTUP_TIMEOUT.as_secs(),
                last_fault.map_or("no telemetry".into(), shm_types::fault::describe)
            ));
        }
        rig.check_alive()?;
        check_interrupt()?;
        std::thread::sleep(POLL);
    }
}

/// Builds the report from the measured figures.
fn assemble(
    plan: &BenchPlan,
    ns: &str,
    m: &mut Measured,
    compare: Option<&svd::SvdComparison>,
) -> (BenchReport, hdrhistogram::Histogram<u64>) {
    let a = &plan.args;
    let (e2e, measured_by) = match &m.plant {
        Some(p) => (p.end_to_end_ns.to_histogram(), "viper-sim"),
        None => (m.collector.reconstructed_end_to_end(), "servoctl"),
    };
    let c = &m.collector;
    let period_ns = if m.status.period_ns > 0 {
        m.status.period_ns
    } else {
        FLOOR_PERIOD_NS
    };
    let nominal_rate_hz = 1e9 / period_ns as f64;
    let r = c.rate(period_ns);
    let features = match plan.kind {
        TaskKind::Pbvs => Some(6),
        TaskKind::Ibvs if m.n_points > 0 => Some(2 * m.n_points),
        TaskKind::Ibvs => a.points.map(|n| 2 * n),
    };
    let config = BenchConfig {
        scheme: m.scheme.clone(),
        task: a.task.clone(),
        points: a.points.or((m.n_points > 0).then_some(m.n_points)),
        features,
        duration_s: a.duration,
        warmup_s: a.warmup,
        namespace: ns.to_string(),
        attached: a.attach,
        rt_priority: a.rt_priority,
        cpu: a.cpu,
        lock_memory: a.lock_memory,
        spin_us: a.spin_us,
    };
    let machine = MachineReport {
        machine: Machine::probe(),
        servod_rt: RtState::from_bits(m.status.rt_requested, m.status.rt_granted),
        viper_sim_rt: m
            .plant
            .as_ref()
            .map(|p| RtState::from_bits(p.rt.requested, p.rt.granted)),
        bench_rt: RtState::from_bits(m.floor.grant.requested, m.floor.grant.granted),
    };
    let rate = RateReport {
        ticks: r.ticks,
        window_s: round3(r.span_s),
        rate_hz: round3(r.rate_hz),
        mean_period_ns: (r.mean_period_ns * 1e3).round() / 1e3,
        deadline_drift_ns: r.deadline_drift_ns,
        nominal_rate_hz,
        within_1_percent: (r.rate_hz - nominal_rate_hz).abs() <= 0.01 * nominal_rate_hz,
    };
    let jitter = Distribution::of(&c.wake_jitter);
    let floor_jitter = Distribution::of(&m.floor.wake_jitter);
    let warnings = report::warnings(&WarningInputs {
        config: &config,
        machine: &machine,
        rate: &rate,
        telemetry_dropped: r.telemetry_lost,
        missed_deadlines: r.missed_deadlines,
        stale_ticks: c.stale_ticks,
    });
    let report = BenchReport {
        schema: SCHEMA,
        config,
        machine,
        end_to_end_latency_ns: Distribution::of(&e2e),
        end_to_end_measured_by: measured_by,
        latency: breakdown::LatencyBreakdown {
            timing: breakdown::mode_name(c.stages.mode),
            apply: m.plant.as_ref().map(|p| p.apply.clone()),
            sample_to_read_ns: Distribution::of(&c.stages.sample_to_read),
            read_to_publish_ns: Distribution::of(&c.stages.read_to_publish),
            publish_to_receipt_ns: m
                .plant
                .as_ref()
                .map(|p| Distribution::of(&p.publish_to_receipt_ns.to_histogram())),
            receipt_to_apply_ns: m
                .plant
                .as_ref()
                .map(|p| Distribution::of(&p.receipt_to_apply_ns.to_histogram())),
            sample_to_receipt_ns: Distribution::of(&e2e),
            end_to_end_ns: m
                .plant
                .as_ref()
                .map(|p| Distribution::of(&p.end_to_end_applied_ns.to_histogram())),
            phase_ns: Distribution::of(&c.stages.phase),
            sample_ticks: c.stages.sample_ticks,
            deadline_ticks: c.stages.deadline_ticks,
            timer_floor_ns: floor_jitter,
        },
        compute_ns: Distribution::of(&c.compute),
        tick_ns: Distribution::of(&c.tick),
        wake_jitter_ns: jitter,
        period_ns: Distribution::of(&c.period),
        rate,
        missed_deadlines: r.missed_deadlines,
        samples: SampleReport {
            skipped: c.samples_skipped,
            reused: c.samples_reused,
            stale_ticks: c.stale_ticks,
            fault_ticks: c.fault_ticks,
            commands_observed: c.commands_observed,
            commands_missed_by_servoctl: c.commands_missed,
        },
        telemetry: TelemetryReport {
            received: c.telemetry_received,
            dropped: r.telemetry_lost,
        },
        baselines: Baselines {
            timer_floor: FloorReport {
                wake_jitter_ns: floor_jitter,
                missed_deadlines: m.floor.missed_deadlines,
                jitter_ratio_p99: ratio(jitter.p99_ns, floor_jitter.p99_ns),
                jitter_ratio_max: ratio(jitter.max_ns, floor_jitter.max_ns),
            },
            compare_svd: compare.map(|c| c.report()),
        },
        plant: m.plant.as_ref().map(|p| PlantFigures {
            ticks: p.ticks,
            missed_deadlines: p.missed_deadlines,
            wake_late_ns: Distribution::of(&p.wake_late_ns.to_histogram()),
            watchdog_trips: p.watchdog_trips,
            commands_applied: p.commands_applied,
        }),
        warnings,
    };
    (report, e2e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        bench: BenchArgs,
    }

    fn args(extra: &[&str]) -> BenchArgs {
        Cli::try_parse_from(std::iter::once("bench").chain(extra.iter().copied()))
            .expect("parses")
            .bench
    }

    #[test]
    fn defaults_are_ten_seconds_of_classic_ibvs() {
        let a = args(&[]);
        assert_eq!(a.duration, 10.0, "default window 10 s");
        assert_eq!(a.task, "ibvs", "image-based task");
        assert!(a.scheme.is_none(), "classic is chosen at start-up");
    }

    #[test]
    fn invalid_arguments_are_refused_before_anything_starts() {
        let refused = |extra: &[&str]| {
            let mut a = args(extra);
            a.attach = a.attach || extra.contains(&"--attach");
            plan(&a).err().map(|e| e.to_string())
        };
        for (flags, word) in [
            (&["--duration", "0"][..], "--duration"),
            (&["--duration", "nan"][..], "--duration"),
            (&["--task", "vvs"][..], "--task"),
            (&["--points", "17"][..], "--points"),
            (&["--points", "8", "--attach"][..], "--attach"),
            (&["--rt-priority", "120", "--attach"][..], "--rt-priority"),
        ] {
            let msg = refused(flags).unwrap_or_else(|| panic!("{flags:?} must be refused"));
            assert!(msg.contains(word), "{flags:?}: {msg}");
        }
    }

    #[test]
    fn attach_needs_no_binaries() {
        let a = args(&["--attach", "--servod", "/nonexistent"]);
        assert!(plan(&a).is_ok(), "attach starts nothing");
    }
}
