//! `servod`: the real-time visual-servoing daemon.
//!
//! Exit codes: 0 clean stop (Ctrl-C / SIGTERM, zero velocity published) or
//! valid configuration; 1 start-up failure (bad arguments or configuration,
//! another daemon on the namespace, IPC, the `--record` file); 2 the
//! `--robot` cannot be loaded (unreadable or invalid URDF, unknown link).
//! `servod replay`: 0 every command matches bit for bit, 3 a command
//! differs (the first tick is reported), 1 the file cannot be replayed
//! (unreadable, truncated, corrupt, incomplete).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use daemon::config::{self, DaemonConfig, Resolved};
use daemon::controller::Controller;
use daemon::record;
use daemon::robot::ConfiguredRobot;
use daemon::rt::clock::WaitStrategy;
use daemon::rt::options::describe;
use daemon::rt::{run_recording, LoopConfig};
use daemon::shutdown::Shutdown;
use shm_types::ServiceNames;
use std::path::PathBuf;

/// Real-time visual-servoing daemon for the Viper s850 (and the papers' robots).
#[derive(Debug, Parser)]
#[command(
    version,
    after_help = "Examples:\n  servod --namespace rig1\n  servod --config /etc/servod/servod.toml\n  \
                  servod --lockstep --scheme classic\n  servod --timing clock\n  servod --rt-priority 80 --cpu 1 --lock-memory\n  \
                  servod --scheme classic --record run.mcap\n  servod replay run.mcap\n  \
                  servod check-config /etc/servod/servod.toml\n  \
                  servod --robot urdf:robots/panda/panda.urdf --base panda_link0 --tip panda_link8"
)]
struct Args {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// Configuration file (TOML); flags override its values.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Service namespace shared with viper-sim and servoctl [default: servod].
    #[arg(long)]
    namespace: Option<String>,
    /// Scheme active at start: hold, classic, gpm, directional, fusion, weighted [default: hold].
    #[arg(long)]
    scheme: Option<String>,
    /// Main task: ibvs (image points) or pbvs (translation + θu) [default: ibvs].
    #[arg(long)]
    task: Option<String>,
    /// Answer each plant sample exactly once (reproducible runs).
    #[arg(long)]
    lockstep: bool,
    /// Real-time timing: locked (tick when the plant's samples arrive, own
    /// deadline as fallback) or clock (own deadlines only) [default: locked].
    #[arg(long, value_name = "MODE")]
    timing: Option<String>,
    /// Locked timing: wait for the samples on the plant's event, spin
    /// (busy-poll the subscriber; burns a core), or hybrid[:US] (the event,
    /// and a spin from US before the next sample is due to US after it;
    /// default 50) [default: hybrid].
    #[arg(long, value_name = "HOW")]
    sample_wait: Option<String>,
    /// Locked timing: fallback deadline this long after the next sample is
    /// due, µs, below one period [default: half a period].
    #[arg(long, value_name = "US")]
    lock_slack_us: Option<u64>,
    /// Control period, µs [default: 1000].
    #[arg(long)]
    period_us: Option<u64>,
    /// Samples older than this are stale → zero velocity, ms [default: 20].
    /// In lockstep: how long to wait for a missing camera sample.
    #[arg(long)]
    max_sample_age_ms: Option<f64>,
    /// A camera sample stating its frame period is stale (zero velocity)
    /// after this many missed frames, 1..=100 [default: 3].
    #[arg(long, value_name = "K")]
    stale_frames: Option<u32>,
    /// Between camera frames: joint (move the features with the camera's
    /// motion since the exposure) or none (hold them) [default: joint].
    #[arg(long, value_name = "HOW")]
    feature_prediction: Option<String>,
    /// Acceleration and jerk limits on the law's q̇: off, or franka (the
    /// FR3's published 10 rad/s², 5000 rad/s³; `[shaping]` in the file for
    /// a share of them or per-joint values) [default: off].
    #[arg(long, value_name = "PROFILE")]
    shaping: Option<String>,
    /// Blend time of a scheme switch (and of the ramp after a fault), s [default: 0.1].
    #[arg(long)]
    blend_s: Option<f64>,
    /// SCHED_FIFO priority of the loop thread (1..=99); refused → warning.
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Pin the loop thread to this CPU; refused → warning.
    #[arg(long)]
    cpu: Option<usize>,
    /// mlockall and pre-fault memory before the loop starts; refused → warning.
    #[arg(long)]
    lock_memory: bool,
    /// Sleep until this many µs before each deadline, then spin (0 = sleep only).
    #[arg(long)]
    spin_us: Option<u64>,
    /// Log level (error, warn, info, debug, trace) [default: info]; RUST_LOG overrides.
    #[arg(long)]
    log_level: Option<String>,
    /// Robot servoed: viper850, gantry6, cartesian2d, panda_dh or
    /// urdf:FILE (then --base and --tip) [default: the model each joint
    /// sample names]. A sample of another robot is a model-mismatch fault.
    #[arg(long, value_name = "SPEC")]
    robot: Option<String>,
    /// Base link of a urdf:FILE robot (the fixed frame of fMe).
    #[arg(long, value_name = "LINK")]
    base: Option<String>,
    /// Tip link of a urdf:FILE robot (the end-effector e; eMc is the camera mount).
    #[arg(long, value_name = "LINK")]
    tip: Option<String>,
    /// Record every tick's inputs, requests, command and telemetry to this MCAP file.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Validate a configuration file: prints every error with its key; exit 0 if valid.
    CheckConfig {
        /// The TOML file to check.
        file: PathBuf,
    },
    /// Recompute a recording's commands offline and compare them bit for bit:
    /// exit 0 all match, 3 a command differs, 1 the file cannot be replayed.
    Replay {
        /// A file written by `servod --record`.
        file: PathBuf,
        /// Print the report as one JSON document.
        #[arg(long)]
        json: bool,
    },
    /// Rewrite a recording servod never finished (killed, power cut) into a
    /// valid indexed MCAP file that replays up to its last complete tick:
    /// exit 0 recovered, 1 the file cannot be read or written.
    Recover {
        /// The unfinished file.
        input: PathBuf,
        /// The file to write (created or replaced).
        output: PathBuf,
        /// Print the report as one JSON document.
        #[arg(long)]
        json: bool,
    },
}

fn main() {
    // Before any thread or file exists: the umask is process-wide.
    daemon::security::restrict_umask();
    let args = Args::parse();
    match &args.command {
        Some(Cmd::CheckConfig { file }) => std::process::exit(check_config(file)),
        Some(Cmd::Replay { file, json }) => std::process::exit(replay(file, *json)),
        Some(Cmd::Recover {
            input,
            output,
            json,
        }) => std::process::exit(recover(input, output, *json)),
        None => {}
    }
    // First, before any step that can block: a signal during start-up
    // still ends servod (see `daemon::shutdown`).
    let shutdown = match Shutdown::install() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("servod: error: {e:#}");
            std::process::exit(1);
        }
    };
    let resolved = match resolve(&args) {
        Ok(r) => r,
        Err(problems) => {
            for p in &problems {
                eprintln!("servod: error: {p}");
            }
            std::process::exit(1);
        }
    };
    // Read once, before anything is opened: a bad file or link ends servod here.
    let robot = match resolved.robot.as_ref().map(|c| c.load()).transpose() {
        Ok(robot) => robot,
        Err(e) => {
            eprintln!("servod: error: {e}");
            std::process::exit(2);
        }
    };
    init_logging(&resolved.log_level);
    if let Err(e) = run_daemon(resolved, robot, args.record.as_deref(), &shutdown) {
        eprintln!("servod: error: {e:#}");
        std::process::exit(1);
    }
}

fn check_config(file: &std::path::Path) -> i32 {
    match config::load(file).and_then(|c| c.resolve()) {
        Ok(r) => {
            if let Some(Err(e)) = r.robot.as_ref().map(|c| c.load()) {
                eprintln!("{}: {e}", file.display());
                return 1;
            }
            println!("{}: valid", file.display());
            0
        }
        Err(problems) => {
            for p in &problems {
                eprintln!("{}: {p}", file.display());
            }
            1
        }
    }
}

/// `servod replay`: the report on stdout, errors on stderr.
fn replay(file: &std::path::Path, json: bool) -> i32 {
    let report = match record::replay_file(file) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("servod: error: {}: {e}", file.display());
            return 1;
        }
    };
    if json {
        match serde_json::to_string_pretty(&report) {
            Ok(text) => println!("{text}"),
            Err(e) => eprintln!("servod: error: cannot print the report: {e}"),
        }
    } else {
        print_replay(file, &report);
    }
    if report.matched {
        0
    } else {
        3
    }
}

/// `servod recover`: the report on stdout, errors on stderr.
fn recover(input: &std::path::Path, output: &std::path::Path, json: bool) -> i32 {
    let r = match record::recover_file(input, output) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("servod: error: {}: {e}", input.display());
            return 1;
        }
    };
    if json {
        match serde_json::to_string_pretty(&r) {
            Ok(text) => println!("{text}"),
            Err(e) => eprintln!("servod: error: cannot print the report: {e}"),
        }
        return 0;
    }
    println!(
        "{} → {}: {} ticks, {} requests, {} messages kept ({} bytes)",
        input.display(),
        output.display(),
        r.ticks,
        r.requests,
        r.messages,
        r.bytes_written
    );
    if r.messages_dropped > 0 {
        println!(
            "left out {} messages of the incomplete last tick",
            r.messages_dropped
        );
    }
    match (&r.stopped_at, r.was_finished) {
        (Some(why), _) => println!("reading stopped at the unfinished end: {why}"),
        (None, true) => println!("the input was a finished recording"),
        (None, false) => {}
    }
    0
}

fn print_replay(file: &std::path::Path, r: &record::ReplayReport) {
    println!(
        "{}: {} ticks ({}, scheme {} at start), {} requests applied",
        file.display(),
        r.ticks,
        r.mode,
        r.scheme,
        r.requests_applied
    );
    if let Some(robot) = &r.robot {
        println!("robot: {robot} (rebuilt from the header)");
    }
    if r.recorded_git_revision != r.replay_git_revision {
        println!(
            "note: recorded by git {}, replayed by git {}: a code change may change commands",
            r.recorded_git_revision, r.replay_git_revision
        );
    }
    match &r.first_mismatch {
        None => println!(
            "every command matches bit for bit ({} compared)",
            r.commands_compared
        ),
        Some(m) => println!(
            "MISMATCH: {} of {} commands differ; first at tick {}: {} recorded {}, replayed {}",
            r.mismatched_commands, r.commands_compared, m.tick, m.field, m.recorded, m.replayed
        ),
    }
}

/// File, then flags on top, then one validation of the whole.
fn resolve(args: &Args) -> Result<Resolved, Vec<config::ConfigProblem>> {
    let mut cfg = match &args.config {
        Some(path) => config::load(path)?,
        None => DaemonConfig::default(),
    };
    overlay(&mut cfg, args);
    cfg.resolve()
}

fn overlay(cfg: &mut DaemonConfig, a: &Args) {
    fn set<T: Clone>(slot: &mut Option<T>, flag: &Option<T>) {
        if flag.is_some() {
            slot.clone_from(flag);
        }
    }
    set(&mut cfg.namespace, &a.namespace);
    set(&mut cfg.scheme, &a.scheme);
    set(&mut cfg.task, &a.task);
    set(&mut cfg.period_us, &a.period_us);
    set(&mut cfg.timing, &a.timing);
    set(&mut cfg.sample_wait, &a.sample_wait);
    set(&mut cfg.lock_slack_us, &a.lock_slack_us);
    set(&mut cfg.max_sample_age_ms, &a.max_sample_age_ms);
    set(&mut cfg.stale_frames, &a.stale_frames);
    set(&mut cfg.feature_prediction, &a.feature_prediction);
    set(&mut cfg.shaping.profile, &a.shaping);
    set(&mut cfg.blend_s, &a.blend_s);
    set(&mut cfg.log_level, &a.log_level);
    set(&mut cfg.robot, &a.robot);
    set(&mut cfg.base_link, &a.base);
    set(&mut cfg.tip_link, &a.tip);
    set(&mut cfg.rt.priority, &a.rt_priority);
    set(&mut cfg.rt.cpu, &a.cpu);
    set(&mut cfg.rt.spin_us, &a.spin_us);
    if a.lockstep {
        cfg.lockstep = Some(true);
    }
    if a.lock_memory {
        cfg.rt.lock_memory = Some(true);
    }
}

fn init_logging(level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .init();
}

fn run_daemon(
    r: Resolved,
    robot: Option<ConfiguredRobot>,
    record_path: Option<&std::path::Path>,
    shutdown: &Shutdown,
) -> Result<()> {
    let names = ServiceNames::new(&r.namespace).context("namespace")?;
    let _lock = daemon::instance::InstanceLock::acquire(&r.namespace)?;
    if stopped_during_start_up(shutdown) {
        return Ok(());
    }
    // Created before the loop thread (and before mlockall): the ring is
    // preallocated and pre-faulted here, the file opened and its header written.
    let recording = match record_path {
        Some(path) => {
            let params = r
                .params
                .iter()
                .map(|(s, n, v)| record::header::Param::from_config(s, n, v))
                .collect();
            let header = record::Header::new(r.controller.clone(), r.task.clone(), params)
                .with_robot(robot.as_ref().map(|c| c.record.clone()));
            // The file's 3D view draws the arm servod runs: a second copy of it.
            let arm = r.robot.as_ref().map(|c| c.load_arm()).transpose()?;
            let arm = servod_schemas::scene::RobotModels::new(arm);
            let (recorder, writer) = record::writer::start_drawing(path, &header, arm)?;
            tracing::info!(file = %path.display(), "recording");
            Some((recorder, writer))
        }
        None => None,
    };
    let (recorder, writer) = recording.unzip();
    if stopped_during_start_up(shutdown) {
        return Ok(());
    }
    let stop = shutdown.clone();
    let loop_cfg = LoopConfig {
        period_ns: r.controller.period_ns,
        wait: match r.spin_us {
            0 => WaitStrategy::Sleep,
            us => WaitStrategy::SleepThenSpin { spin_ns: us * 1000 },
        },
        lockstep: r.controller.lockstep,
        timing: r.timing,
        lock_slack_ns: r.lock_slack_ns,
    };
    // The loop thread creates its own ports (iceoryx2 ports are not Send).
    let worker = std::thread::Builder::new()
        .name("servod-loop".into())
        .spawn(move || loop_thread(r, robot, names, loop_cfg, stop, recorder))
        .context("cannot start the loop thread")?;
    let joined = worker.join();
    // The loop thread dropped its recorder on the way out: finish the file
    // even when the loop failed, so what was recorded stays readable.
    let recorded = writer.map(record::Writer::finish);
    let summary = joined.map_err(|_| anyhow::anyhow!("the loop thread panicked"))??;
    tracing::info!(
        ticks = summary.ticks,
        missed_deadlines = summary.missed_deadlines,
        worst_compute_us = summary.worst_compute_ns as f64 / 1e3,
        failed_sends = summary.failed_sends,
        record_dropped = summary.record_dropped,
        "servod stopped; zero velocity published"
    );
    if let Some(w) = recorded {
        let w = w.context("the recording")?;
        tracing::info!(
            ticks = w.ticks,
            requests = w.requests,
            dropped = w.dropped,
            bytes = w.bytes,
            "recording finished"
        );
        if w.dropped > 0 {
            tracing::warn!(
                "the recorder dropped {} records (ring full): the file cannot be replayed \
                 exactly; record to a faster disk",
                w.dropped
            );
        }
    }
    Ok(())
}

/// Logs a stop requested before the loop started; true if there was one.
fn stopped_during_start_up(shutdown: &Shutdown) -> bool {
    let stopped = shutdown.requested();
    if stopped {
        tracing::info!("servod stopped during start-up; nothing was commanded");
    }
    stopped
}

fn loop_thread(
    r: Resolved,
    robot: Option<ConfiguredRobot>,
    names: ServiceNames,
    loop_cfg: LoopConfig,
    stop: Shutdown,
    mut recorder: Option<record::Recorder>,
) -> Result<daemon::rt::LoopSummary> {
    daemon::io::quiet_iceoryx_logs();
    let mut ctl = Controller::new(r.controller.clone(), r.task.clone())?;
    if let Some(robot) = robot {
        ctl.set_robot(robot.code, robot.model);
    }
    for (scheme, name, value) in &r.params {
        ctl.apply_param(scheme, name, value)
            .map_err(|_| anyhow::anyhow!("schemes.{scheme}.{name}: rejected"))?;
    }
    ctl.warm_up();
    if stopped_during_start_up(&stop) {
        return Ok(daemon::rt::LoopSummary::default());
    }
    let ports = daemon::io::Ports::open(&names)?;
    if stopped_during_start_up(&stop) {
        return Ok(daemon::rt::LoopSummary::default());
    }
    let grant = r.rt.apply();
    for w in &grant.warnings {
        tracing::warn!("{w}");
    }
    ctl.rt_requested = grant.requested;
    ctl.rt_granted = grant.granted;
    tracing::info!(
        namespace = %r.namespace,
        scheme = ctl.scheme(),
        lockstep = loop_cfg.lockstep,
        timing = ?loop_cfg.timing,
        period_us = loop_cfg.period_ns / 1000,
        rt = %describe(grant.granted),
        "servod running"
    );
    stop.loop_started();
    Ok(run_recording(
        &mut ctl,
        &ports,
        &loop_cfg,
        stop.flag(),
        recorder.as_mut(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent_and_replay_parses() {
        Args::command().debug_assert();
        let a = Args::try_parse_from(["servod", "replay", "run.mcap", "--json"]).expect("parses");
        assert!(
            matches!(a.command, Some(Cmd::Replay { json: true, .. })),
            "replay subcommand with --json: {a:?}"
        );
        let a = Args::try_parse_from(["servod", "--record", "r.mcap"]).expect("parses");
        assert_eq!(
            a.record.as_deref(),
            Some(std::path::Path::new("r.mcap")),
            "--record"
        );
    }
}
