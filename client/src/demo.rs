//! `servoctl demo`: start `servod` and then `viper-sim` (found next to
//! `servoctl`) on a private namespace `demo-<pid>` in real-time mode, servo
//! to a target pose with one scheme, stop when the feature error has settled,
//! report.
//!
//! The children are supervised by `client::children::Children`: their own
//! process group, logs in `--log-dir`, stopped on drop with `SIGTERM`, up to
//! `STOP_GRACE`, then `SIGKILL`.
//!
//! Files: `demo_plan` (what is started), `demo_servo` (servoing the started
//! rig and judging convergence), `demo_camera` (`--camera rendered`),
//! `demo_franka` (`--robot franka-sim`).

use crate::demo_plan::{shipped_file, DemoPlan};
use crate::demo_servo::{ensure_plant_enabled, servo_rig, wait_for_daemon};
use anyhow::{Context, Result};
use client::binaries::{build_siblings_under_cargo, resolve_binaries};
use client::children::{self, Children};
use client::output::DemoSummary;
use client::rpc::{Refused, Session};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long a child gets between `SIGTERM` and `SIGKILL`.
pub const STOP_GRACE: Duration = Duration::from_secs(2);

/// Default desired pose c*Mo: 0.5 m in front of the camera, no rotation
/// (translation m, θu rad).
pub const DEFAULT_TARGET: [f64; 6] = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0];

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
            client::args::check_path(p, flag)?;
        }
    }
    let target = match &args.target {
        None => DEFAULT_TARGET,
        Some(v) => client::args::pose_from_user(&v[..3], &v[3..], "--target")?,
    };
    client::args::check_scheme(&args.scheme, "--scheme")?;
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
    client::privilege::spawn_allowed("demo")?;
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
}
