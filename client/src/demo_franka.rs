//! `servoctl demo --robot franka-sim`: a simulated FR3 driven through its
//! own network interface. Starts, on a private namespace and a free TCP
//! port:
//!
//! 1. franka-sim (`run-franka-sim-server`, PyPI `franka-sim`, from
//!    `$FRANKA_SIM_SERVER`, else `target/franka-venv` beside servoctl's
//!    profile directory, else `PATH`) with both enforcement flags, on the
//!    project's Panda MJCF (`FR3_MJCF`, no download);
//! 2. `franka-plant` connected to it, writing the URDF the simulated robot
//!    serves into the log directory;
//! 3. servod on that URDF (`--base link0 --tip link8`) with
//!    `plants/franka/servod-fr3.toml`;
//! 4. `servod-virtual-camera` with `plants/franka/camera-fr3.toml`;
//!
//! then enables the plant and servoes as the other demos do. The children
//! stop in reverse order: servod, the camera, franka-plant (which ramps the
//! arm to rest and ends its motion), franka-sim.

use crate::demo_plan::{shipped_file, DemoPlan, FrankaSimPlan};
use anyhow::{anyhow, Context, Result};
use client::children::Children;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The `--robot` value of this demo.
pub const ROBOT: &str = "franka-sim";
/// servod's configuration for the FR3 (camera mount, desired pose, gain).
pub const SERVOD_CONFIG: &str = "plants/franka/servod-fr3.toml";
/// The virtual camera's scene.
pub const CAMERA_CONFIG: &str = "plants/franka/camera-fr3.toml";
/// franka-sim's physics model, offline.
pub const MJCF: &str = "plants/mujoco/panda/panda.xml";
/// How long franka-sim and franka-plant get to come up.
const STARTUP: Duration = Duration::from_secs(30);

/// Finds franka-sim's server and the shipped files.
pub fn plan() -> Result<FrankaSimPlan> {
    let server = sim_server()?;
    let franka_plant = client::binaries::sibling_binary("franka-plant")?;
    let camera = client::binaries::sibling_binary("servod-virtual-camera")?;
    client::binaries::check_binary(&franka_plant, "(build it: cargo build -p franka_plant)")?;
    client::binaries::check_binary(&camera, "(build it: cargo build -p virtual_camera)")?;
    Ok(FrankaSimPlan {
        server,
        franka_plant,
        camera,
        servod_config: shipped_file(SERVOD_CONFIG)?,
        camera_config: shipped_file(CAMERA_CONFIG)?,
        mjcf: shipped_file(MJCF)?,
    })
}

fn sim_server() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("FRANKA_SIM_SERVER") {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().context("cannot locate the servoctl executable")?;
    let venv = exe
        .parent()
        .and_then(Path::parent)
        .map(|target| target.join("franka-venv/bin/run-franka-sim-server"));
    if let Some(p) = venv.filter(|p| p.is_file()) {
        return Ok(p);
    }
    let on_path = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join("run-franka-sim-server"))
            .find(|p| p.is_file())
    });
    on_path.ok_or_else(|| {
        anyhow!(
            "run-franka-sim-server not found: make its venv (python3 -m venv target/franka-venv && \
             target/franka-venv/bin/pip install -r plants/franka/requirements-sim.txt) or set FRANKA_SIM_SERVER"
        )
    })
}

/// Starts the four processes, enables the plant and servoes; stops them
/// in reverse order whatever happens.
pub fn run_with(
    plan: &DemoPlan,
    f: &FrankaSimPlan,
    ns: &str,
    children: &mut Children,
) -> Result<client::output::DemoSummary> {
    let result = start_and_servo(plan, f, ns, children);
    for name in [
        "servod",
        "servod-virtual-camera",
        "franka-plant",
        "franka-sim",
    ] {
        children.stop(name);
    }
    result
}

fn start_and_servo(
    plan: &DemoPlan,
    f: &FrankaSimPlan,
    ns: &str,
    children: &mut Children,
) -> Result<client::output::DemoSummary> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .context("cannot pick a free port for franka-sim")?
        .port();
    let mjcf = sim_mjcf(&f.mjcf, &plan.log_dir)?;
    let mut sim_args = vec![format!("FR3_MJCF={}", mjcf.display())];
    sim_args.push(f.server.display().to_string());
    sim_args.extend(
        [
            "--no-gripper",
            "--enforce-comm-constraints",
            "--enforce-motion-limits",
            "--port",
        ]
        .map(str::to_string),
    );
    sim_args.push(port.to_string());
    let sim_log = plan.log_dir.join("franka-sim.log");
    children.spawn(
        "franka-sim",
        Path::new("/usr/bin/env"),
        &sim_args,
        sim_log.clone(),
    )?;
    wait_for(children, &sim_log, "Server ready for new client connection")?;

    let urdf = plan.log_dir.join("fr3.urdf");
    let plant_args: Vec<String> = [
        "--namespace",
        ns,
        "--host",
        &format!("127.0.0.1:{port}"),
        "--realtime",
        "ignore",
        "--urdf-out",
        &urdf.display().to_string(),
        "--enable",
    ]
    .map(str::to_string)
    .to_vec();
    let plant_log = plan.log_dir.join("franka-plant.log");
    children.spawn("franka-plant", &f.franka_plant, &plant_args, plant_log)?;
    let deadline = Instant::now() + STARTUP;
    while !urdf.is_file() {
        children.check_alive()?;
        client::interrupt::check_interrupt()?;
        if Instant::now() >= deadline {
            return Err(anyhow!(
                "franka-plant did not connect within {} s",
                STARTUP.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let robot = [
        "--robot".to_string(),
        format!("urdf:{}", urdf.display()),
        "--base".into(),
        "link0".into(),
        "--tip".into(),
        "link8".into(),
    ];
    let mut daemon_args = vec!["--namespace".to_string(), ns.to_string()];
    let config = plan
        .config
        .clone()
        .unwrap_or_else(|| f.servod_config.clone());
    daemon_args.extend(["--config".to_string(), config.display().to_string()]);
    daemon_args.extend(robot.iter().cloned());
    let mut camera_args = vec!["--namespace".to_string(), ns.to_string()];
    let scene = plan
        .plant_config
        .clone()
        .unwrap_or_else(|| f.camera_config.clone());
    camera_args.extend(["--config".to_string(), scene.display().to_string()]);
    camera_args.extend(robot.iter().cloned());
    children.spawn(
        "servod",
        &plan.servod,
        &daemon_args,
        plan.log_dir.join("servod.log"),
    )?;
    children.spawn(
        "servod-virtual-camera",
        &f.camera,
        &camera_args,
        plan.log_dir.join("servod-virtual-camera.log"),
    )?;
    eprintln!(
        "demo: franka-sim on port {port}, franka-plant, the virtual camera and servod up on {ns}"
    );
    crate::demo_servo::servo_started_rig(plan, ns, children)
}

/// The project's Panda MJCF with heavier rotor armature (0.4 kg m² on
/// joints 1–4, 0.2 on 5–7), written into `dir`: franka-sim's explicit
/// joint-velocity servo, tuned for its FR3 model, is unstable on the light
/// Panda MJCF (joint 1 chatters at ±0.35 rad/s with a zero command).
fn sim_mjcf(src: &Path, dir: &Path) -> Result<PathBuf> {
    let text = std::fs::read_to_string(src).with_context(|| src.display().to_string())?;
    let meshes = src.parent().unwrap_or(Path::new(".")).join("meshes/");
    let text = text
        .replace("armature=\"0.1\"", "armature=\"0.4\"")
        .replace("armature=\"0.05\"", "armature=\"0.2\"")
        .replace("file=\"meshes/", &format!("file=\"{}", meshes.display()));
    let out = dir.join("franka-sim-panda.xml");
    std::fs::write(&out, text).with_context(|| out.display().to_string())?;
    Ok(out)
}

/// Waits until `log` holds `needle` (the child checked meanwhile).
fn wait_for(children: &mut Children, log: &Path, needle: &str) -> Result<()> {
    let deadline = Instant::now() + STARTUP;
    loop {
        children.check_alive()?;
        client::interrupt::check_interrupt()?;
        if std::fs::read_to_string(log).is_ok_and(|t| t.contains(needle)) {
            return Ok(());
        }
        if Instant::now() >= deadline {
            return Err(anyhow!(
                "franka-sim did not come up within {} s (see {})",
                STARTUP.as_secs(),
                log.display()
            ));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}
