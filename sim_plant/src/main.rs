//! `viper-sim`: the plant process. Emulates the Viper s850 servo interface
//! and its cameras behind iceoryx2 services of one namespace, in real time
//! (1 kHz, absolute deadlines) or in lockstep with the daemon.
//!
//! Exit codes: 0 after a clean stop (Ctrl-C, SIGTERM, `--duration-s`),
//! 1 on an IPC set-up error (or `--latency-out` not writable), 2 on a usage
//! or configuration error.
//!
//! Real-time options (`--rt-priority`, `--cpu`, `--lock-memory`, `--spin-us`)
//! are those of `servod`; a refused one is a warning. With `--latency-out
//! FILE` the run's statistics (end-to-end latency histogram, wake-up
//! lateness, deadlines, RT grant) are written as JSON on exit; SIGUSR1
//! restarts the measurement (`servoctl bench` sends it when its window opens).

use anyhow::Context;
use clap::Parser;
use realtime::options::{describe, RtGrant, RtOptions};
use sim_plant::io::{quiet_iceoryx2_logs, PlantIo};
use sim_plant::run::{run_lockstep, run_realtime, PlantRunReport, RunLimits, RunStats};
use sim_plant::{Plant, PlantConfig};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Emulated Viper s850 servo interface and cameras for servod.
#[derive(Debug, Parser)]
#[command(name = "viper-sim", version)]
struct Args {
    /// Service namespace: services are `<ns>/joint_state`, `<ns>/sensor`, …
    #[arg(long, default_value = shm_types::services::DEFAULT_NAMESPACE)]
    namespace: String,
    /// Plant configuration (TOML of `PlantConfig`; unknown keys are errors).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Robot simulated: viper850 (default), gantry6, cartesian2d, panda_dh,
    /// or urdf:FILE with --base and --tip (limits from the file, camera on
    /// the tip link). Overrides the configuration's `robot`.
    #[arg(long, value_name = "SPEC")]
    robot: Option<String>,
    /// Base link of a urdf:FILE robot.
    #[arg(long, value_name = "LINK")]
    base: Option<String>,
    /// Tip link of a urdf:FILE robot (the camera is mounted on it).
    #[arg(long, value_name = "LINK")]
    tip: Option<String>,
    /// Lockstep: publish sample k, wait for the command answering it, step one period.
    #[arg(long)]
    lockstep: bool,
    /// Initial joint positions in rad (m for prismatic joints), one per joint,
    /// space or comma separated, e.g. `--q0 0,-1.2,2.7,0,1,0`.
    #[arg(long, num_args = 1.., value_delimiter = ',', allow_negative_numbers = true)]
    q0: Option<Vec<f64>>,
    /// Watchdog timeout, ms (default 10): no fresh command for longer → zero velocity.
    #[arg(long, value_name = "MS")]
    watchdog_ms: Option<f64>,
    /// Exit after this wall-clock time, s.
    #[arg(long, value_name = "S")]
    duration_s: Option<f64>,
    /// Lockstep: exit once this much simulated time has passed, s.
    #[arg(long, value_name = "S", requires = "lockstep")]
    sim_duration_s: Option<f64>,
    /// Log filter (`error`, `warn`, `info`, `debug`, or a tracing directive).
    #[arg(long, default_value = "info")]
    log_level: String,
    /// Start with the servo stopped (send `Enable` on plant_control to move).
    #[arg(long)]
    start_stopped: bool,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    print_config: bool,
    /// SCHED_FIFO priority of the plant loop (1..=99); refused → warning.
    #[arg(long, value_name = "N")]
    rt_priority: Option<i32>,
    /// Pin the plant loop to this CPU; refused → warning.
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// mlockall and pre-fault memory before the loop starts; refused → warning.
    #[arg(long)]
    lock_memory: bool,
    /// Sleep until this many µs before each deadline, then spin (0 = sleep only).
    #[arg(long, value_name = "US", default_value_t = 0)]
    spin_us: u64,
    /// Real time: when a command takes effect — arrival (as it comes: the
    /// old set-point up to that instant, the new one after), latch:US (at
    /// US µs after the cycle's publication) or tick (at the next publication).
    #[arg(long, value_name = "WHEN", default_value = "arrival", value_parser = sim_plant::apply::Apply::parse)]
    apply: sim_plant::apply::Apply,
    /// Real time: after each publication, busy-poll for servod's answer this
    /// many µs before waiting on its event (0 = the event only; a few % of a
    /// core for tens of µs less latency).
    #[arg(long, value_name = "US", default_value_t = 0)]
    command_spin_us: u64,
    /// On exit, write the run's statistics as JSON to FILE (end-to-end
    /// latency histogram, wake-up lateness, deadlines, RT grant). SIGUSR1
    /// restarts the measurement.
    #[arg(long, value_name = "FILE")]
    latency_out: Option<PathBuf>,
    #[command(flatten)]
    camera: sim_plant::camera::CameraArgs,
}

/// Set by SIGUSR1: the loop restarts its statistics at the next tick.
static RESTART_MEASUREMENT: AtomicBool = AtomicBool::new(false);

extern "C" fn on_sigusr1(_: libc::c_int) {
    RESTART_MEASUREMENT.store(true, Ordering::Relaxed);
}

/// Installs the SIGUSR1 handler (SA_RESTART, so sleeps and polls resume).
fn install_restart_handler() -> anyhow::Result<()> {
    // SAFETY: the handler only stores to an atomic (async-signal-safe); the
    // sigaction struct is zero-initialised and then filled in.
    let rc = unsafe {
        let mut sa: libc::sigaction = core::mem::zeroed();
        sa.sa_sigaction = on_sigusr1 as extern "C" fn(libc::c_int) as libc::sighandler_t;
        sa.sa_flags = libc::SA_RESTART;
        libc::sigemptyset(&mut sa.sa_mask);
        libc::sigaction(libc::SIGUSR1, &sa, core::ptr::null_mut())
    };
    if rc != 0 {
        anyhow::bail!(
            "cannot install the SIGUSR1 handler: {}",
            std::io::Error::last_os_error()
        );
    }
    Ok(())
}

impl Args {
    fn rt_options(&self) -> RtOptions {
        RtOptions {
            priority: self.rt_priority,
            cpu: self.cpu,
            lock_memory: self.lock_memory,
        }
    }
}

/// Longest `--duration-s` / `--sim-duration-s`, s (a year).
const MAX_DURATION_S: f64 = 3.2e7;

/// Flags the configuration does not check.
fn check_flags(args: &Args, period_s: f64) -> anyhow::Result<()> {
    for (flag, v) in [
        ("--duration-s", args.duration_s),
        ("--sim-duration-s", args.sim_duration_s),
    ] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0 && v <= MAX_DURATION_S) {
                anyhow::bail!("{flag} must be in (0, {MAX_DURATION_S}] s, got {v}");
            }
        }
    }
    if args.command_spin_us as f64 * 1e-6 >= period_s {
        anyhow::bail!(
            "--command-spin-us {} must be shorter than the period ({} µs)",
            args.command_spin_us,
            period_s * 1e6
        );
    }
    if args.spin_us as f64 * 1e-6 >= period_s {
        anyhow::bail!(
            "--spin-us {} must be shorter than the period ({} µs)",
            args.spin_us,
            period_s * 1e6
        );
    }
    if let Some(p) = args.rt_priority {
        if !(1..=99).contains(&p) {
            anyhow::bail!("--rt-priority must be in 1..=99, got {p}");
        }
    }
    Ok(())
}

/// The configuration file (or the default scene) with the flags applied.
fn config(args: &Args) -> anyhow::Result<PlantConfig> {
    let mut cfg = match &args.config {
        Some(path) => {
            PlantConfig::load(path).with_context(|| format!("--config {}", path.display()))?
        }
        None => PlantConfig::default(),
    };
    if let Some(robot) = &args.robot {
        cfg.robot.clone_from(robot);
    }
    if args.base.is_some() {
        cfg.base_link.clone_from(&args.base);
    }
    if args.tip.is_some() {
        cfg.tip_link.clone_from(&args.tip);
    }
    if let Some(q0) = &args.q0 {
        cfg.q0 = Some(q0.clone());
    }
    if let Some(ms) = args.watchdog_ms {
        cfg.watchdog_s = ms * 1e-3;
    }
    cfg.start_stopped |= args.start_stopped;
    cfg.validate()
        .context("invalid configuration (check --robot / --base / --tip / --q0 / --watchdog-ms)")?;
    check_flags(args, cfg.period_s)?;
    if args.camera.camera_render != sim_plant::camera::RenderKind::Off {
        args.camera
            .options()
            .validate(&cfg)
            .map_err(anyhow::Error::msg)?;
    }
    args.camera
        .exact_timing(cfg.period_s)
        .map_err(anyhow::Error::msg)?;
    Ok(cfg)
}

fn init_logging(level: &str) -> anyhow::Result<()> {
    let filter = tracing_subscriber::EnvFilter::try_new(level)
        .with_context(|| format!("--log-level {level:?}: use error, warn, info or debug"))?;
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    Ok(())
}

fn report(plant: &Plant, io: &PlantIo, stats: &RunStats) {
    let c = plant.counters();
    let l = stats.latency.summary();
    eprintln!(
        "viper-sim: {} ticks, {} missed deadlines, worst wake-up {:.0} µs late; commands: {} applied, \
         {} rejected, {} ignored, {} stale; {} watchdog trips; {} requests; \
         command latency (n = {}): p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        stats.ticks,
        stats.missed_deadlines,
        stats.worst_wake_late_ns as f64 / 1e3,
        c.commands_applied,
        c.commands_rejected,
        c.commands_ignored,
        stats.stale_commands,
        c.watchdog_trips,
        io.counters.requests,
        l.count,
        l.p50_us,
        l.p99_us,
        l.max_us,
    );
}

/// Writes the run report to `path` (through a temporary file and a rename,
/// so a reader never sees half a file).
fn write_report(path: &std::path::Path, report: &PlantRunReport) -> anyhow::Result<()> {
    let text = serde_json::to_string(report).context("cannot serialize the run report")?;
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .with_context(|| format!("--latency-out {}: cannot write", path.display()))
}

fn run(args: &Args, mut plant: Plant) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("cannot install the Ctrl-C handler")?;
    install_restart_handler()?;
    quiet_iceoryx2_logs();
    let mut io = PlantIo::open(&args.namespace)?;
    if args.camera.camera_render != sim_plant::camera::RenderKind::Off {
        let cam = sim_plant::camera::RenderedCamera::open(
            args.camera.options(),
            &plant,
            io.names(),
            args.lockstep,
        )
        .map_err(anyhow::Error::msg)?;
        tracing::info!(camera = ?cam.options(), "rendering the camera on {}", io.names().image);
        io.camera = Some(cam);
    }
    let timing = args
        .camera
        .exact_timing(plant.period_s())
        .map_err(anyhow::Error::msg)?;
    if let Some(t) = timing {
        tracing::info!(
            period_ns = t.period_ns,
            latency_ns = t.latency_ns,
            "exact camera samples at their own rate"
        );
    }
    plant.set_frame_timing(timing);
    let limits = RunLimits {
        duration_s: args.duration_s,
        sim_duration_s: args.sim_duration_s,
        spin_ns: args.spin_us.saturating_mul(1_000),
        apply: args.apply,
        command_spin_ns: args.command_spin_us.saturating_mul(1_000),
    };
    let grant: RtGrant = args.rt_options().apply();
    for w in &grant.warnings {
        tracing::warn!("{w}");
    }
    tracing::info!(
        namespace = %args.namespace,
        robot = plant.robot().name(),
        lockstep = args.lockstep,
        state = ?plant.state(),
        rt = %describe(grant.granted),
        "viper-sim started"
    );
    let stats = if args.lockstep {
        run_lockstep(&mut plant, &mut io, &limits, &stop)
    } else {
        run_realtime(&mut plant, &mut io, &limits, &stop, &RESTART_MEASUREMENT)
    };
    tracing::info!("viper-sim stopped");
    report(&plant, &io, &stats);
    if let Some(path) = &args.latency_out {
        write_report(
            path,
            &PlantRunReport::new(&stats, &plant, &grant, args.lockstep, args.apply),
        )?;
    }
    Ok(())
}

fn main() -> ExitCode {
    // Nothing the plant creates is open to other users (as servod,
    // `daemon::security::restrict_umask`; iceoryx2's own files are owner-only).
    // SAFETY: umask has no preconditions; read the mask, then add 0o007.
    unsafe { libc::umask(libc::umask(0o077) | 0o007) };
    let args = Args::parse();
    let plant = match config(&args).and_then(|cfg| Ok(Plant::new(cfg)?)) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("viper-sim: {e:#}");
            return ExitCode::from(2);
        }
    };
    if args.print_config {
        print!("{}", plant.effective_config().to_toml());
        return ExitCode::SUCCESS;
    }
    if let Err(e) = init_logging(&args.log_level) {
        eprintln!("viper-sim: {e:#}");
        return ExitCode::from(2);
    }
    match run(&args, plant) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("viper-sim: {e:#}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_definition_is_consistent() {
        Args::command().debug_assert();
    }

    #[test]
    fn q0_accepts_negative_comma_separated_radians() {
        let a = Args::try_parse_from(["viper-sim", "--q0", "0,-1.2,2.7,0,1,0"]).expect("parses");
        assert_eq!(
            a.q0,
            Some(vec![0.0, -1.2, 2.7, 0.0, 1.0, 0.0]),
            "six values in rad"
        );
        let b =
            Args::try_parse_from(["viper-sim", "--q0", "0", "-1.2", "--lockstep"]).expect("parses");
        assert_eq!(
            b.q0,
            Some(vec![0.0, -1.2]),
            "space-separated values, negative included"
        );
        assert!(b.lockstep, "a flag after --q0 is still a flag");
    }
}
