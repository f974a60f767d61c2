//! `servod-vision`: frames → AprilTag 36h11 → `SensorSample`s on `<ns>/sensor`.
//!
//! Exit codes: 0 after a clean stop (Ctrl-C, SIGTERM, `--duration-s`,
//! `--max-frames`, the end of a folder), 1 on a set-up error, 2 on a usage error.

use anyhow::{bail, Context};
use clap::Parser;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use vision::detect::{DetectorOptions, TagDetector};
use vision::source::{FolderSource, FrameSource, ImageServiceSource, Next};
use vision::stats::Stats;
use vision::{SamplePort, Vision};

/// AprilTag 36h11 front end of servod: frames in, SensorSamples out.
#[derive(Debug, Parser)]
#[command(name = "servod-vision", version)]
struct Args {
    /// Service namespace: frames from `<ns>/image`, samples to `<ns>/sensor`.
    #[arg(long, default_value = shm_types::services::DEFAULT_NAMESPACE)]
    namespace: String,
    /// Frame source: `image` (the `<ns>/image` service), `folder:DIR` (PNG
    /// frames with DIR/frames.json), `v4l2:/dev/videoN` (feature `v4l2`).
    #[arg(long, default_value = "image")]
    source: String,
    /// Tag size (side of the outer black border), m. It must be the target
    /// size servod's desired pose is given for.
    #[arg(long, value_name = "M", default_value_t = 0.2)]
    tag_size_m: f64,
    /// Only this 36h11 id is the target (default: the best-decided tag).
    #[arg(long, value_name = "ID")]
    tag_id: Option<u32>,
    /// Detect quads on an image decimated by this factor (ViSP's
    /// setAprilTagQuadDecimate; corners are refined at full resolution).
    #[arg(long, value_name = "F", default_value_t = 2.0)]
    quad_decimate: f32,
    /// Detector threads.
    #[arg(long, value_name = "N", default_value_t = 1)]
    threads: u8,
    /// Write one JSON line per frame (processing time, age, corners) to FILE.
    #[arg(long, value_name = "FILE")]
    stats_out: Option<PathBuf>,
    /// Do not publish (detect and record only: folders, benchmarks).
    #[arg(long)]
    no_publish: bool,
    /// Exit after this wall-clock time, s.
    #[arg(long, value_name = "S")]
    duration_s: Option<f64>,
    /// Exit after this many frames.
    #[arg(long, value_name = "N")]
    max_frames: Option<u64>,
    /// The camera's frame rate, 1 ..= 10000 Hz: stated in every sample
    /// (`frame_period_ns`), so that servod holds a frame for its
    /// --stale-frames periods instead of --max-sample-age-ms [default:
    /// unknown].
    #[arg(long, value_name = "HZ")]
    camera_rate_hz: Option<f64>,
    /// V4L2: image size asked of the camera, px.
    #[arg(long, value_name = "PX", default_value_t = 640)]
    width: u32,
    #[arg(long, value_name = "PX", default_value_t = 480)]
    height: u32,
    /// V4L2: the camera's calibration `px,py,u0,v0` (pixels, pixel centres
    /// at integer coordinates, as ViSP's vpCameraParameters).
    #[arg(long, value_name = "PX,PY,U0,V0", value_delimiter = ',', num_args = 4)]
    intrinsics: Option<Vec<f64>>,
    /// List the V4L2 devices and exit.
    #[arg(long)]
    list_devices: bool,
    /// Log filter (`error`, `warn`, `info`, `debug`).
    #[arg(long, default_value = "info")]
    log_level: String,
}

fn open_source(args: &Args) -> anyhow::Result<Box<dyn FrameSource>> {
    let names = shm_types::ServiceNames::new(&args.namespace)?;
    if args.source == "image" {
        return Ok(Box::new(ImageServiceSource::open(&names)?));
    }
    if let Some(dir) = args.source.strip_prefix("folder:") {
        let s = FolderSource::open(std::path::Path::new(dir))?;
        tracing::info!("{} PNG frames in {dir}", s.len());
        return Ok(Box::new(s));
    }
    if let Some(dev) = args.source.strip_prefix("v4l2:") {
        return open_v4l2(args, dev);
    }
    bail!(
        "--source {:?}: use image, folder:DIR or v4l2:/dev/videoN",
        args.source
    )
}

#[cfg(feature = "v4l2")]
fn open_v4l2(args: &Args, dev: &str) -> anyhow::Result<Box<dyn FrameSource>> {
    let Some(k) = &args.intrinsics else {
        bail!("--source v4l2:… needs --intrinsics px,py,u0,v0 (the camera's calibration)");
    };
    let s = vision::v4l2::V4l2Source::open(dev, args.width, args.height, [k[0], k[1], k[2], k[3]])?;
    Ok(Box::new(s))
}

#[cfg(not(feature = "v4l2"))]
fn open_v4l2(_: &Args, _: &str) -> anyhow::Result<Box<dyn FrameSource>> {
    bail!("this servod-vision was built without V4L2: cargo build -p vision --features v4l2")
}

fn list_devices() -> anyhow::Result<()> {
    #[cfg(feature = "v4l2")]
    {
        let devices = vision::v4l2::list_devices();
        if devices.is_empty() {
            println!("no V4L2 devices");
        }
        for (path, name) in devices {
            println!("{path}\t{name}");
        }
        Ok(())
    }
    #[cfg(not(feature = "v4l2"))]
    bail!("this servod-vision was built without V4L2: cargo build -p vision --features v4l2")
}

fn check(args: &Args) -> anyhow::Result<()> {
    if let Some(d) = args.duration_s {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration-s must be positive, got {d}");
        }
    }
    if let Some(k) = &args.intrinsics {
        if !(shm_types::all_finite(k) && k[0] > 0.0 && k[1] > 0.0) {
            bail!("--intrinsics must be finite with positive focal lengths");
        }
    }
    Ok(())
}

fn run(args: &Args) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("cannot install the Ctrl-C handler")?;
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let options = DetectorOptions {
        quad_decimate: args.quad_decimate,
        threads: args.threads,
        ..DetectorOptions::default()
    };
    let detector = TagDetector::new(options, args.tag_id, args.tag_size_m)?;
    let stats = Stats::new(args.stats_out.as_deref())
        .with_context(|| format!("--stats-out {:?}", args.stats_out))?;
    let mut vision = Vision::new(detector, stats);
    if let Some(hz) = args.camera_rate_hz {
        if !(hz.is_finite() && (1.0..=10_000.0).contains(&hz)) {
            anyhow::bail!("--camera-rate-hz {hz}: give a rate in [1, 10000] Hz");
        }
        vision.frame_period_ns = (1e9 / hz).round() as u32;
    }
    let mut source = open_source(args)?;
    let names = shm_types::ServiceNames::new(&args.namespace)?;
    let mut port = if args.no_publish {
        None
    } else {
        Some(SamplePort::open(&names).map_err(anyhow::Error::msg)?)
    };
    tracing::info!(namespace = %args.namespace, source = %args.source, tag_size_m = args.tag_size_m, "servod-vision started");
    let start = realtime::clock::now_ns();
    let end = args.duration_s.map(|d| start + (d * 1e9) as u64);
    let mut next_log = start + 1_000_000_000;
    while !stop.load(Ordering::Relaxed) {
        let now = realtime::clock::now_ns();
        if end.is_some_and(|e| now >= e)
            || args.max_frames.is_some_and(|m| vision.stats.frames >= m)
        {
            break;
        }
        let next = vision.step(source.as_mut(), &mut |s| {
            if let Some(p) = &mut port {
                p.publish(s);
            }
        })?;
        match next {
            Next::Frame => {}
            // iceoryx2 subscribers have no wake-up of their own: poll finely.
            Next::Idle => std::thread::sleep(Duration::from_micros(200)),
            Next::End => break,
        }
        if now >= next_log {
            next_log = now + 1_000_000_000;
            tracing::debug!("{}", vision.stats.summary(source.rejected()));
        }
    }
    vision.stats.flush();
    eprintln!("servod-vision: {}", vision.stats.summary(source.rejected()));
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    let filter = match tracing_subscriber::EnvFilter::try_new(&args.log_level) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("servod-vision: --log-level: {e}");
            return ExitCode::from(2);
        }
    };
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    if args.list_devices {
        return match list_devices() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("servod-vision: {e:#}");
                ExitCode::from(1)
            }
        };
    }
    if let Err(e) = check(&args) {
        eprintln!("servod-vision: {e:#}");
        return ExitCode::from(2);
    }
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("servod-vision: {e:#}");
            ExitCode::from(1)
        }
    }
}
