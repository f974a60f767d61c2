//! `servod`: the real-time visual-servoing daemon.
//!
//! Exit codes: 0 clean stop (Ctrl-C / SIGTERM, zero velocity published),
//! 1 start-up failure (bad arguments, another daemon on the namespace, IPC).

use anyhow::{Context, Result};
use clap::Parser;
use core::sync::atomic::{AtomicBool, Ordering};
use daemon::controller::{Controller, ControllerConfig};
use daemon::rt::clock::WaitStrategy;
use daemon::rt::options::{describe, RtOptions};
use daemon::rt::{run, LoopConfig};
use daemon::task::{TaskConfig, TaskKind};
use shm_types::ServiceNames;
use std::sync::Arc;

/// Real-time visual-servoing daemon for the Viper s850 (and the papers' robots).
#[derive(Debug, Parser)]
#[command(version, after_help = "Examples:\n  servod --namespace rig1\n  servod --lockstep --scheme classic\n  servod --rt-priority 80 --cpu 1 --lock-memory")]
struct Args {
    /// Service namespace shared with viper-sim and servoctl.
    #[arg(long, default_value = shm_types::services::DEFAULT_NAMESPACE)]
    namespace: String,
    /// Scheme active at start (hold, classic, gpm, directional, fusion, weighted).
    #[arg(long, default_value = "hold")]
    scheme: String,
    /// Main task: ibvs (image points) or pbvs (translation + θu).
    #[arg(long, default_value = "ibvs")]
    task: String,
    /// Answer each plant sample exactly once (reproducible runs).
    #[arg(long)]
    lockstep: bool,
    /// Control period, µs.
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// Samples older than this are stale → zero velocity, ms.
    #[arg(long, default_value_t = 20.0)]
    max_sample_age_ms: f64,
    /// Blend time of a scheme switch (and of the ramp after a fault), s.
    #[arg(long, default_value_t = 0.1)]
    blend_s: f64,
    /// SCHED_FIFO priority of the loop thread (1..=99).
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Pin the loop thread to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// mlockall and pre-fault memory before the loop starts.
    #[arg(long)]
    lock_memory: bool,
    /// Sleep until this many µs before each deadline, then spin (0 = sleep only).
    #[arg(long, default_value_t = 0)]
    spin_us: u64,
    /// Log level (error, warn, info, debug, trace); RUST_LOG overrides.
    #[arg(long, default_value = "info")]
    log_level: String,
}

fn main() {
    let args = Args::parse();
    init_logging(&args.log_level);
    if let Err(e) = run_daemon(args) {
        eprintln!("servod: error: {e:#}");
        std::process::exit(1);
    }
}

fn init_logging(level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
}

fn configs(args: &Args) -> Result<(ControllerConfig, TaskConfig, LoopConfig)> {
    anyhow::ensure!(args.period_us >= 100, "--period-us {} is below 100 µs", args.period_us);
    anyhow::ensure!(
        args.max_sample_age_ms.is_finite() && args.max_sample_age_ms > 0.0,
        "--max-sample-age-ms must be a positive number of ms"
    );
    anyhow::ensure!(
        args.blend_s.is_finite() && (0.0..=10.0).contains(&args.blend_s),
        "--blend-s must be within [0, 10] s"
    );
    let kind = TaskKind::parse(&args.task)
        .with_context(|| format!("--task {:?}: use one of {:?}", args.task, TaskKind::NAMES))?;
    let period_ns = args.period_us * 1000;
    let ctl = ControllerConfig {
        period_ns,
        max_sample_age_ns: (args.max_sample_age_ms * 1e6) as u64,
        blend_s: args.blend_s,
        lockstep: args.lockstep,
        initial_scheme: args.scheme.clone(),
    };
    let wait = match args.spin_us {
        0 => WaitStrategy::Sleep,
        us => WaitStrategy::SleepThenSpin { spin_ns: us * 1000 },
    };
    let task = TaskConfig { kind, ..TaskConfig::default() };
    Ok((ctl, task, LoopConfig { period_ns, wait, lockstep: args.lockstep }))
}

fn run_daemon(args: Args) -> Result<()> {
    let names = ServiceNames::new(&args.namespace).context("--namespace")?;
    let (ctl_cfg, task_cfg, loop_cfg) = configs(&args)?;
    let _lock = daemon::instance::InstanceLock::acquire(&args.namespace)?;
    let stop = Arc::new(AtomicBool::new(false));
    let handler_stop = stop.clone();
    ctrlc::set_handler(move || handler_stop.store(true, Ordering::Relaxed))
        .context("cannot install the SIGINT/SIGTERM handler")?;
    let rt = RtOptions { priority: args.rt_priority, cpu: args.cpu, lock_memory: args.lock_memory };
    let ns = args.namespace.clone();
    // The loop thread creates its own ports (iceoryx2 ports are not Send).
    let worker = std::thread::Builder::new()
        .name("servod-loop".into())
        .spawn(move || -> Result<daemon::rt::LoopSummary> {
            daemon::io::quiet_iceoryx_logs();
            let mut ctl = Controller::new(ctl_cfg, task_cfg)?;
            ctl.warm_up();
            let ports = daemon::io::Ports::open(&names)?;
            let grant = rt.apply();
            for w in &grant.warnings {
                tracing::warn!("{w}");
            }
            ctl.rt_requested = grant.requested;
            ctl.rt_granted = grant.granted;
            tracing::info!(
                namespace = %ns,
                scheme = ctl.scheme(),
                lockstep = loop_cfg.lockstep,
                period_us = loop_cfg.period_ns / 1000,
                rt = %describe(grant.granted),
                "servod running"
            );
            Ok(run(&mut ctl, &ports, &loop_cfg, &stop))
        })
        .context("cannot start the loop thread")?;
    let summary = worker.join().map_err(|_| anyhow::anyhow!("the loop thread panicked"))??;
    tracing::info!(
        ticks = summary.ticks,
        missed_deadlines = summary.missed_deadlines,
        worst_compute_us = summary.worst_compute_ns as f64 / 1e3,
        failed_sends = summary.failed_sends,
        "servod stopped; zero velocity published"
    );
    Ok(())
}
