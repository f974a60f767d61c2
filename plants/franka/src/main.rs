//! `franka-plant`: drives a Franka FR3 through its FCI (franka-rs) for
//! servod. Connects by host name, publishes `JointState` every FCI cycle,
//! writes servod's newest valid command shaped to the arm's limits, serves
//! `plant_control`. See plants/franka/README.md.
//!
//! Exit codes: 0 after a clean stop (Ctrl-C, SIGTERM, `--duration-s`; an
//! active motion is ramped to rest first), 1 when the robot cannot be
//! reached or the connection is lost, 2 on a usage error.

use anyhow::Context;
use clap::Parser;
use franka::{RealtimeConfig, Robot, RobotOptions};
use franka_plant::arm::{run, LoopConfig};
use franka_plant::command::DEFAULT_WATCHDOG_MS;
use franka_plant::io::ArmIo;
use franka_plant::limits::{self, Limits};
use franka_plant::stats::CycleStats;
use realtime::options::{describe, RtOptions};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// servod's plant for a Franka FR3 on its FCI (franka-rs).
#[derive(Debug, Parser)]
#[command(name = "franka-plant", version)]
struct Args {
    /// Robot host name or IP (FCI), optionally `:PORT` (default 1337).
    #[arg(long)]
    host: String,
    /// Service namespace shared with servod.
    #[arg(long, default_value = shm_types::services::DEFAULT_NAMESPACE)]
    namespace: String,
    /// libfranka's real-time check: `enforce` (needs a PREEMPT_RT kernel,
    /// as on a real arm) or `ignore` (franka-sim, development).
    #[arg(long, default_value = "enforce", value_parser = ["enforce", "ignore"])]
    realtime: String,
    /// Write the URDF the robot serves (GetRobotModel) to this file, for
    /// servod (`--robot urdf:FILE --base link0 --tip link8`) and the camera.
    #[arg(long, value_name = "FILE")]
    urdf_out: Option<PathBuf>,
    /// Start the motion at once (otherwise wait for `Enable` on plant_control).
    #[arg(long)]
    enable: bool,
    /// Watchdog: no valid servod command for longer → ramp to zero, ms.
    #[arg(long, default_value_t = DEFAULT_WATCHDOG_MS)]
    watchdog_ms: f64,
    /// Wait up to this long in each cycle for servod's answer to its
    /// sample, µs (0: use the newest command at once).
    #[arg(long, default_value_t = 200.0)]
    answer_wait_us: f64,
    /// Share of the published FR3 velocity limits used (0, 1].
    #[arg(long, default_value_t = limits::DEFAULT_VELOCITY_SCALE)]
    velocity_scale: f64,
    /// Share of the published FR3 acceleration limit used (0, 1].
    #[arg(long, default_value_t = limits::DEFAULT_ACCELERATION_SCALE)]
    acceleration_scale: f64,
    /// Share of the published FR3 jerk limit used (0, 1].
    #[arg(long, default_value_t = limits::DEFAULT_JERK_SCALE)]
    jerk_scale: f64,
    /// Exit after this wall-clock time, s (a motion is ramped to rest first).
    #[arg(long, value_name = "S")]
    duration_s: Option<f64>,
    /// Write the loop's figures as JSON to this file on exit.
    #[arg(long, value_name = "FILE")]
    stats_out: Option<PathBuf>,
    /// SCHED_FIFO priority of the FCI loop (1..=99). Without it the loop runs
    /// at normal priority (franka-rs raises it to SCHED_FIFO 99 while
    /// connecting, as libfranka does; franka-plant then sets this).
    #[arg(long, value_name = "N")]
    rt_priority: Option<i32>,
    /// Pin the FCI loop to this CPU.
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// mlockall and pre-fault memory before the loop starts.
    #[arg(long)]
    lock_memory: bool,
    /// Log filter (`error`, `warn`, `info`, `debug`).
    #[arg(long, default_value = "info")]
    log_level: String,
}

fn main() -> ExitCode {
    let args = Args::parse();
    sim_plant::io::init_logging(&args.log_level);
    for (flag, share) in [
        ("--velocity-scale", args.velocity_scale),
        ("--acceleration-scale", args.acceleration_scale),
        ("--jerk-scale", args.jerk_scale),
    ] {
        if !(share.is_finite() && share > 0.0 && share <= 1.0) {
            eprintln!("franka-plant: {flag} must be in (0, 1], got {share}");
            return ExitCode::from(2);
        }
    }
    let limits = Limits::scaled(
        args.velocity_scale,
        args.acceleration_scale,
        args.jerk_scale,
    );
    if let Err(e) = limits.validate() {
        eprintln!("franka-plant: {e}");
        return ExitCode::from(2);
    }
    if !(args.watchdog_ms.is_finite() && (1.0..=1000.0).contains(&args.watchdog_ms)) {
        eprintln!("franka-plant: --watchdog-ms must be in [1, 1000]");
        return ExitCode::from(2);
    }
    if !(args.answer_wait_us.is_finite() && (0.0..=800.0).contains(&args.answer_wait_us)) {
        eprintln!("franka-plant: --answer-wait-us must be in [0, 800] (within the 1 ms cycle)");
        return ExitCode::from(2);
    }
    match run_plant(&args, limits) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("franka-plant: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run_plant(args: &Args, limits: Limits) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("cannot install the signal handler")?;
    }
    let rt_config = match args.realtime.as_str() {
        "ignore" => RealtimeConfig::Ignore,
        _ => RealtimeConfig::Enforce,
    };
    let robot = Robot::with_options(&args.host, RobotOptions::new(rt_config))
        .with_context(|| format!("cannot connect to the robot at {}", args.host))?;
    tracing::info!(
        "connected to {} (FCI {:?}, server version {})",
        args.host,
        robot.fci_version(),
        robot.server_version()
    );
    let urdf = robot
        .robot_model()
        .context("the robot did not serve its URDF (GetRobotModel)")?;
    let model = kinematics::UrdfRobot::from_str(&urdf, "link0", "link8")
        .context("the robot's URDF has no link0 → link8 chain")?;
    let limits = limits.with_urdf_positions(&model);
    limits.validate().map_err(anyhow::Error::msg)?;
    if let Some(path) = &args.urdf_out {
        write_atomically(path, &urdf)?;
        tracing::info!("robot URDF written to {}", path.display());
    }
    let mut io = ArmIo::open(&args.namespace).context("cannot open the iceoryx2 services")?;
    apply_rt(args);
    let cfg = LoopConfig {
        limits,
        watchdog_ns: (args.watchdog_ms * 1e6) as u64,
        answer_wait_ns: (args.answer_wait_us * 1e3) as u64,
        enable_at_start: args.enable,
        end_ns: args
            .duration_s
            .map(|s| realtime::clock::now_ns() + (s * 1e9) as u64),
    };
    let mut stats = CycleStats::default();
    let result = run(&robot, &mut io, &cfg, &stop, &mut stats);
    let report = stats.report();
    tracing::info!(
        "{} cycles, {} missed (longest gap {:.1} ms), success rate min {:.3} mean {:.3}, {} answered in cycle",
        report.cycles,
        report.missed_cycles,
        report.longest_gap_ms,
        report.success_rate_min,
        report.success_rate_mean,
        report.answered_in_cycle
    );
    if let Some(path) = &args.stats_out {
        let text = serde_json::json!({ "stats": report, "io": io.counters }).to_string();
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    result
}

/// Sets the loop thread's scheduling: the requested SCHED_FIFO priority, or
/// back to SCHED_OTHER (franka-rs left it at SCHED_FIFO 99 when connecting).
fn apply_rt(args: &Args) {
    let opts = RtOptions {
        priority: args.rt_priority,
        cpu: args.cpu,
        lock_memory: args.lock_memory,
    };
    if args.rt_priority.is_none() {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: a valid sched_param; 0 names the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) } != 0 {
            tracing::warn!(
                "cannot return to SCHED_OTHER: {}",
                std::io::Error::last_os_error()
            );
        }
    }
    let grant = opts.apply();
    for w in &grant.warnings {
        tracing::warn!("{w}");
    }
    tracing::info!("real-time options granted: {}", describe(grant.granted));
}

/// Writes `text` to `path` through a temporary file and a rename, so that a
/// reader never sees half a URDF.
fn write_atomically(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}
