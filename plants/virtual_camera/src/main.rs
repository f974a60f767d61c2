//! `servod-virtual-camera`: exact features of a target, computed from the
//! arm's joint states, published on `<ns>/sensor` at a camera rate and
//! latency, stamped at exposure (the stamp and seq of the joint sample of
//! the exposure instant). For rigs whose plant has no camera: franka-plant
//! against franka-sim in the tests and `servoctl demo --robot franka-sim`.
//!
//! Exit codes: 0 after a clean stop (Ctrl-C, SIGTERM, `--duration-s`),
//! 1 on an IPC set-up error, 2 on a usage or configuration error.

use anyhow::Context;
use clap::Parser;
use realtime::clock::now_ns;
use shm_types::{SensorSample, FORMAT_VERSION};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use virtual_camera::camera::Camera;
use virtual_camera::exposure::Exposure;
use virtual_camera::io::CameraIo;

/// A virtual eye-in-hand camera: joint states in, exact target features out.
#[derive(Debug, Parser)]
#[command(name = "servod-virtual-camera", version)]
struct Args {
    /// Service namespace shared with the arm's plant and servod.
    #[arg(long, default_value = shm_types::services::DEFAULT_NAMESPACE)]
    namespace: String,
    /// A viper-sim configuration (TOML): `[camera]` (eMc, intrinsics),
    /// `[target]` (layout, cMo at `q0`) and `q0`; the rest is ignored.
    #[arg(long, value_name = "FILE")]
    config: PathBuf,
    /// The arm's model: urdf:FILE (with --base and --tip); overrides the
    /// configuration's `robot`.
    #[arg(long, value_name = "SPEC")]
    robot: Option<String>,
    /// Base link of a urdf:FILE robot.
    #[arg(long, value_name = "LINK")]
    base: Option<String>,
    /// Tip link of a urdf:FILE robot (the camera is mounted on it).
    #[arg(long, value_name = "LINK")]
    tip: Option<String>,
    /// Frames per second, 1 ..= 10000. Each frame states its period
    /// (`frame_period_ns`): servod holds it for its --stale-frames periods
    /// and pairs it with its joint history.
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Exposure → publication, ms.
    #[arg(long, default_value_t = 0.0)]
    latency_ms: f64,
    /// Exit after this wall-clock time, s.
    #[arg(long, value_name = "S")]
    duration_s: Option<f64>,
    /// Log filter.
    #[arg(long, default_value = "info")]
    log_level: String,
}

fn main() -> ExitCode {
    let args = Args::parse();
    sim_plant::io::init_logging(&args.log_level);
    let camera = match camera_of(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("servod-virtual-camera: {e:#}");
            return ExitCode::from(2);
        }
    };
    match run(&args, camera) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("servod-virtual-camera: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn camera_of(args: &Args) -> anyhow::Result<Camera> {
    if !(args.rate_hz.is_finite() && (1.0..=10_000.0).contains(&args.rate_hz)) {
        anyhow::bail!("--rate-hz must be in [1, 10000] (servod takes frame periods up to 1 s)");
    }
    if !(args.latency_ms.is_finite() && (0.0..=1000.0).contains(&args.latency_ms)) {
        anyhow::bail!("--latency-ms must be in [0, 1000]");
    }
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("cannot read {}", args.config.display()))?;
    let robot = args
        .robot
        .as_deref()
        .map(|r| (r, args.base.as_deref(), args.tip.as_deref()));
    Camera::from_toml(&text, robot)
        .with_context(|| format!("configuration {}", args.config.display()))
}

fn run(args: &Args, mut camera: Camera) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("cannot install the signal handler")?;
    }
    let mut io = CameraIo::open(&args.namespace).context("cannot open the iceoryx2 services")?;
    let dof = camera.robot().dof();
    let mut exposure = Exposure::new(args.rate_hz, (args.latency_ms * 1e6) as u64);
    let end = args.duration_s.map(|s| now_ns() + (s * 1e9) as u64);
    let (mut seq, mut refused) = (0u64, 0u64);
    let mut frame = SensorSample::default();
    let mut joints = Vec::with_capacity(16);
    tracing::info!(
        "camera at {} Hz, latency {} ms, on {}",
        args.rate_hz,
        args.latency_ms,
        args.namespace
    );
    while !stop.load(Ordering::Relaxed) && end.is_none_or(|e| now_ns() < e) {
        let wait = exposure
            .next_due_ns()
            .map(|due| due.saturating_sub(now_ns()).min(5_000_000))
            .unwrap_or(5_000_000);
        io.wait(Duration::from_nanos(wait.max(1)));
        joints.clear();
        io.drain_joints(|j| joints.push(*j));
        for j in &joints {
            if j.validate().is_err() || j.n_joints as usize != dof {
                refused += 1;
                continue;
            }
            if !exposure.is_exposure(j.stamp_ns) {
                continue;
            }
            camera.observe(&j.q, &mut frame);
            frame.format_version = FORMAT_VERSION;
            frame.stamp_ns = j.stamp_ns;
            frame.joint_seq = j.seq;
            frame.frame_period_ns = exposure.frame_period_ns();
            exposure.push(j.stamp_ns, frame);
        }
        while let Some(mut f) = exposure.pop_due(now_ns()) {
            seq += 1;
            f.seq = seq;
            io.publish(&f);
        }
    }
    tracing::info!(
        "{seq} frames published, {refused} joint samples refused, {} frames dropped, {} transport errors",
        exposure.dropped,
        io.errors
    );
    Ok(())
}
