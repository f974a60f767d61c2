//! The franka-sim rig: franka-sim (PyPI, the FR3's FCI protocol served by a
//! MuJoCo simulation) in a venv of its own, `franka-plant` connected to it,
//! `servod-virtual-camera` and servod, on a unique namespace and a free TCP
//! port; everything killed when dropped.
//!
//! The venv, `<workspace>/target/franka-venv`, is made on first use from the
//! exact pins of `plants/franka/requirements-sim.txt` (a stamp file holds
//! the pins it was built from; a change rebuilds it), under a `flock` shared
//! by every test process, as [`crate::python::venv`] does for the test venv.
//! franka-sim pins numpy 1.26.4 and mujoco < 3.3, which the test venv's
//! versions contradict, hence two venvs. Offline, its physics model is the
//! project's Panda MJCF (`FR3_MJCF=plants/mujoco/panda/panda.xml`); the URDF
//! it serves is its bundled FR3 model, which `franka-plant --urdf-out`
//! writes for servod and the camera.

use crate::python::{run, workspace_root, FileLock};
use crate::{temp_file, Proc, Rig};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The pinned requirements, relative to the workspace root.
pub const REQUIREMENTS: &str = "plants/franka/requirements-sim.txt";
/// The physics model franka-sim loads offline.
pub const MJCF: &str = "plants/mujoco/panda/panda.xml";
/// servod's configuration for the FR3 (camera mount, desired pose, gain).
pub const SERVOD_CONFIG: &str = "plants/franka/servod-fr3.toml";
/// The virtual camera's scene (camera mount, intrinsics, target at q0).
pub const CAMERA_CONFIG: &str = "plants/franka/camera-fr3.toml";

/// Lines of franka-sim's log that mean the robot would have stopped the arm.
pub const ABORT_MARKERS: [&str; 4] = [
    "motion limit violated",
    "consecutive lost command cycles",
    "aborting the motion",
    "communication_constraints_violation",
];

/// The MJCF franka-sim loads: the project's Panda with heavier rotor
/// armature (0.4 kg m² on joints 1–4, 0.2 on 5–7 instead of 0.1 and 0.05),
/// written under `target/`. franka-sim's joint-velocity servo (450 Nm s/rad
/// on joint 1, applied explicitly each 1 ms step) is tuned for its own FR3
/// model; on the light Panda MJCF it is unstable and joint 1 chatters at
/// ±0.35 rad/s with a zero command. Meshes stay the shipped ones.
pub fn sim_mjcf() -> PathBuf {
    let root = workspace_root();
    let src = root.join(MJCF);
    let meshes = src.parent().expect("the MJCF's folder").join("meshes/");
    let text = fs::read_to_string(&src).expect("the Panda MJCF");
    let text = text
        .replace("armature=\"0.1\"", "armature=\"0.4\"")
        .replace("armature=\"0.05\"", "armature=\"0.2\"")
        .replace("file=\"meshes/", &format!("file=\"{}", meshes.display()));
    let out = root
        .join("target")
        .join(format!("franka-sim-panda-{}.xml", std::process::id()));
    fs::write(&out, text).expect("write the franka-sim MJCF");
    out
}

/// `run-franka-sim-server` of the venv, creating the venv when needed.
pub fn sim_server() -> PathBuf {
    static SERVER: OnceLock<PathBuf> = OnceLock::new();
    SERVER
        .get_or_init(|| ensure(&workspace_root()).unwrap_or_else(|e| panic!("{e}")))
        .clone()
}

fn ensure(root: &Path) -> Result<PathBuf, String> {
    let target = root.join("target");
    fs::create_dir_all(&target).map_err(|e| format!("cannot create {}: {e}", target.display()))?;
    let _lock = FileLock::acquire(&target.join("franka-venv.lock"))?;
    let dir = target.join("franka-venv");
    let server = dir.join("bin").join("run-franka-sim-server");
    let stamp = dir.join("servod-stamp.txt");
    let want = fs::read_to_string(root.join(REQUIREMENTS))
        .map_err(|e| format!("cannot read {REQUIREMENTS}: {e}"))?;
    if server.exists() && fs::read_to_string(&stamp).ok().as_deref() == Some(&want) {
        return Ok(server);
    }
    if dir.exists() {
        fs::remove_dir_all(&dir).map_err(|e| format!("cannot remove {}: {e}", dir.display()))?;
    }
    run(Command::new("python3").args(["-m", "venv"]).arg(&dir))?;
    run(Command::new(dir.join("bin").join("python"))
        .args(["-m", "pip", "--disable-pip-version-check", "--no-input"])
        .args(["install", "--quiet", "-r", REQUIREMENTS])
        .current_dir(root))?;
    let mut f =
        fs::File::create(&stamp).map_err(|e| format!("cannot write {}: {e}", stamp.display()))?;
    f.write_all(want.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", stamp.display()))?;
    Ok(server)
}

/// A TCP port nobody listens on now (the kernel's pick).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind a free port");
    l.local_addr().expect("local address").port()
}

/// A running franka-sim server, its log in a file; SIGINT, then SIGKILL,
/// when dropped.
pub struct FrankaSim {
    pub port: u16,
    pub log: PathBuf,
    proc: Proc,
}

impl FrankaSim {
    /// Starts the server with both enforcement flags and waits until it listens.
    pub fn start(label: &str) -> Self {
        let server = sim_server();
        let port = free_port();
        let log = temp_file(&format!("franka-sim-{label}-{port}.log"), "");
        let out = fs::File::create(&log).expect("sim log");
        let err = out.try_clone().expect("sim log");
        let child = Command::new(server)
            .args(["--no-gripper", "--enforce-comm-constraints"])
            .args(["--enforce-motion-limits", "--port", &port.to_string()])
            .env("FR3_MJCF", sim_mjcf())
            .env("PYTHONUNBUFFERED", "1")
            .current_dir(workspace_root())
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start franka-sim: {e}"));
        let mut sim = Self {
            port,
            log,
            proc: Proc {
                child,
                name: "franka-sim".into(),
            },
        };
        sim.wait_log(
            "Server ready for new client connection",
            Duration::from_secs(60),
        );
        sim
    }

    /// The log so far.
    pub fn log_text(&self) -> String {
        fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits until the log holds `needle`.
    pub fn wait_log(&mut self, needle: &str, timeout: Duration) {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if self.log_text().contains(needle) {
                return;
            }
            if let Ok(Some(s)) = self.proc.child.try_wait() {
                panic!("franka-sim exited ({s}):\n{}", self.log_text());
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!(
            "franka-sim: no `{needle}` within {timeout:?}:\n{}",
            self.log_text()
        );
    }

    /// The log lines that mean the real robot would have stopped the arm.
    pub fn aborts(&self) -> Vec<String> {
        aborts_in(&self.log_text())
    }
}

/// The lines of a franka-sim log carrying one of [`ABORT_MARKERS`].
pub fn aborts_in(log: &str) -> Vec<String> {
    log.lines()
        .filter(|l| ABORT_MARKERS.iter().any(|m| l.contains(m)))
        .map(str::to_owned)
        .collect()
}

impl Drop for FrankaSim {
    fn drop(&mut self) {
        self.proc.signal(libc::SIGINT);
        if self.proc.wait_exit(Duration::from_secs(3)).is_none() {
            let _ = self.proc.child.kill();
        }
    }
}

/// The whole rig: franka-sim, franka-plant, the virtual camera, servod.
pub struct FrankaRig {
    /// Namespace, `plant` (franka-plant) and `daemon` (servod).
    pub rig: Rig,
    pub camera: Option<Proc>,
    /// Dropped last: the plant ends its motion before the simulator goes.
    pub sim: FrankaSim,
    pub urdf: PathBuf,
    pub stats: PathBuf,
}

impl FrankaRig {
    /// Starts franka-sim and franka-plant (motion enabled), waits for the
    /// URDF the plant writes, then the camera (`camera_extra`) and servod
    /// (`daemon_extra`), and waits until servod answers.
    pub fn start(
        label: &str,
        plant_extra: &[&str],
        camera_extra: &[&str],
        daemon_extra: &[&str],
    ) -> Self {
        let sim = FrankaSim::start(label);
        let mut rig = Rig::new(label);
        let urdf = temp_file(&format!("{}-fr3.urdf", rig.ns), "");
        fs::remove_file(&urdf).ok();
        let stats = temp_file(&format!("{}-plant.json", rig.ns), "");
        fs::remove_file(&stats).ok();
        let mut args = vec![
            "--namespace".to_string(),
            rig.ns.clone(),
            "--host".into(),
            format!("127.0.0.1:{}", sim.port),
            "--realtime".into(),
            "ignore".into(),
            "--urdf-out".into(),
            urdf.display().to_string(),
            "--stats-out".into(),
            stats.display().to_string(),
        ];
        args.extend(plant_extra.iter().map(|s| s.to_string()));
        rig.plant = Some(Proc::spawn("franka-plant", &args));
        let start = Instant::now();
        while !urdf.exists() {
            if let Some(p) = rig.plant.as_mut() {
                if let Ok(Some(s)) = p.child.try_wait() {
                    panic!(
                        "franka-plant exited ({s}): {}\nsim log:\n{}",
                        p.stderr(),
                        sim.log_text()
                    );
                }
            }
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "franka-plant wrote no URDF within 30 s"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut me = Self {
            rig,
            camera: None,
            sim,
            urdf,
            stats,
        };
        me.start_camera(camera_extra);
        let mut d = me.robot_args();
        d.extend(["--config".into(), path(SERVOD_CONFIG)]);
        d.extend(daemon_extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = d.iter().map(String::as_str).collect();
        me.rig.start_daemon(&refs);
        me.rig.wait_ready(Duration::from_secs(30));
        me
    }

    /// `--robot urdf:<the plant's URDF> --base link0 --tip link8`.
    pub fn robot_args(&self) -> Vec<String> {
        vec![
            "--robot".into(),
            format!("urdf:{}", self.urdf.display()),
            "--base".into(),
            "link0".into(),
            "--tip".into(),
            "link8".into(),
        ]
    }

    /// (Re)starts the virtual camera.
    pub fn start_camera(&mut self, extra: &[&str]) {
        let mut c = vec!["--namespace".to_string(), self.rig.ns.clone()];
        c.extend(self.robot_args());
        c.extend(["--config".into(), path(CAMERA_CONFIG)]);
        c.extend(extra.iter().map(|s| s.to_string()));
        self.camera = Some(Proc::spawn("servod-virtual-camera", &c));
    }

    /// Ends franka-plant with SIGTERM (it ramps a motion to rest, writes its
    /// figures and exits) and returns its report and stderr.
    pub fn stop_plant(&mut self) -> (serde_json::Value, String) {
        let Some(mut p) = self.rig.plant.take() else {
            return (serde_json::Value::Null, String::new());
        };
        p.signal(libc::SIGTERM);
        let status = p.wait_exit(Duration::from_secs(10));
        let err = p.stderr();
        assert!(
            status.is_some_and(|s| s.success()),
            "franka-plant ends cleanly on SIGTERM ({status:?}): {err}"
        );
        let text = fs::read_to_string(&self.stats).unwrap_or_default();
        (
            serde_json::from_str(&text).unwrap_or(serde_json::Value::Null),
            err,
        )
    }
}

impl Drop for FrankaRig {
    fn drop(&mut self) {
        // servod and the camera first, then the plant (its Drop kills it),
        // then the simulator (a field dropped after this).
        self.rig.daemon = None;
        self.camera = None;
        if std::thread::panicking() {
            if let Some(mut p) = self.rig.plant.take() {
                p.signal(libc::SIGTERM);
                p.wait_exit(Duration::from_secs(5));
                eprintln!("franka-plant's stderr:\n{}", p.stderr());
            }
            let log = self.sim.log_text();
            let tail: Vec<&str> = log.lines().rev().take(40).collect();
            eprintln!("end of franka-sim's log:");
            tail.iter().rev().for_each(|l| eprintln!("{l}"));
        }
        self.rig.plant = None;
    }
}

fn path(rel: &str) -> String {
    workspace_root().join(rel).display().to_string()
}
