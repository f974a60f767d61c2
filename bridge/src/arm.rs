//! Which arm the live 3D view draws, and where its camera sits: the robot
//! and eMc servod runs with, read from servod's own configuration file and
//! flags by servod's own code (`daemon::config`), so the two cannot differ
//! in how they read a key.
//!
//! - `--config servod.toml`: the file servod was started with (`robot`,
//!   `base_link`, `tip_link`, `[camera]` eMc, `namespace`);
//! - `--robot SPEC --base LINK --tip LINK`: servod's flags, over the file.
//!
//! Without either, the view draws the built-in model each joint sample
//! names, with servod's default eMc, as servod does; a URDF arm then gets no
//! arm drawn and a warning. Samples of another robot than the one given
//! (code or number of joints) are not drawn: `ArmWatch` says so in the log.

use anyhow::{anyhow, Result};
use daemon::config::{self, DaemonConfig};
use kinematics::nalgebra::Isometry3;
use servod_schemas::scene::{ArmMismatch, RobotModels};
use std::path::Path;
use std::sync::Mutex;

/// What the 3D view needs besides the samples.
#[derive(Debug)]
pub struct ViewModel {
    pub robots: RobotModels,
    /// End-effector → camera, servod's `[camera]` (default: servod's default).
    pub e_m_c: Isometry3<f64>,
}

impl Default for ViewModel {
    /// servod without a configuration: the model each sample names, servod's default eMc.
    fn default() -> Self {
        Self {
            robots: RobotModels::default(),
            e_m_c: servo::task::TaskConfig::default().e_m_c,
        }
    }
}

/// servod's configuration as the bridge reads it.
#[derive(Debug)]
pub struct ServodSettings {
    pub view: ViewModel,
    /// `namespace` of the file (servod's default without one).
    pub namespace: String,
}

/// Reads servod's file (if any) with the robot flags on top, validated as
/// servod validates it, and loads the robot (a URDF is parsed here).
pub fn servod_settings(
    file: Option<&Path>,
    robot: Option<&str>,
    base: Option<&str>,
    tip: Option<&str>,
) -> Result<ServodSettings> {
    let problems = |p: Vec<config::ConfigProblem>| {
        let what = file.map_or("--robot/--base/--tip".to_string(), |f| {
            format!("--config {}", f.display())
        });
        let list: Vec<String> = p.iter().map(ToString::to_string).collect();
        anyhow!("{what}: {}", list.join("; "))
    };
    let mut cfg = match file {
        Some(path) => config::load(path).map_err(problems)?,
        None => DaemonConfig::default(),
    };
    let set = |slot: &mut Option<String>, flag: Option<&str>| {
        if let Some(v) = flag {
            *slot = Some(v.to_owned());
        }
    };
    set(&mut cfg.robot, robot);
    set(&mut cfg.base_link, base);
    set(&mut cfg.tip_link, tip);
    let resolved = cfg.resolve().map_err(problems)?;
    let configured = resolved
        .robot
        .as_ref()
        .map(|choice| choice.load_arm())
        .transpose()
        // Display only: the spec error already quotes its source.
        .map_err(|e| anyhow!("the robot of the 3D view: {e}"))?;
    Ok(ServodSettings {
        view: ViewModel {
            robots: RobotModels::new(configured),
            e_m_c: resolved.task.e_m_c,
        },
        namespace: resolved.namespace,
    })
}

/// How to give the bridge servod's robot.
const HINT: &str = "start servod-bridge with servod's --config FILE, or the same \
                    --robot SPEC --base LINK --tip LINK as servod";

/// Remembers the last arm problem so that the log says each change once.
#[derive(Debug, Default)]
pub struct ArmWatch {
    last: Mutex<Option<ArmMismatch>>,
}

impl ArmWatch {
    /// What to log when the outcome for a sample differs from the last one:
    /// a warning for a new problem, a note when the arm is drawn again.
    /// No joint sample yet is no problem worth a line.
    pub fn observe(&self, outcome: Result<(), ArmMismatch>) -> Option<(bool, String)> {
        let now = match outcome {
            Err(ArmMismatch::NoJointSample) => return None,
            Err(e) => Some(e),
            Ok(()) => None,
        };
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        if *last == now {
            return None;
        }
        let line = match &now {
            Some(e) => (true, format!("3D view: {e}; the arm is not drawn ({HINT})")),
            None => (
                false,
                "3D view: the plant's robot matches, drawing the arm".into(),
            ),
        };
        *last = now;
        Some(line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{JointState, RobotCode};

    fn panda_path() -> String {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf").to_string()
    }

    #[test]
    fn the_robot_and_camera_mount_come_from_servod_s_file_and_flags() {
        let file = ::tests::temp_file(
            "bridge_servod.toml",
            &format!(
                "namespace = \"rig7\"\nrobot = \"urdf:{}\"\nbase_link = \"panda_link0\"\n\
                 tip_link = \"panda_link8\"\n[camera]\ne_t_c_m = [0.0, 0.0, 0.1]\n",
                panda_path()
            ),
        );
        let s = servod_settings(Some(&file), None, None, None).expect("servod's file");
        assert_eq!(s.namespace, "rig7", "namespace of the file");
        let arm = s.view.robots.configured().expect("a robot given");
        assert_eq!(arm.code, RobotCode::Urdf, "a URDF plant's code");
        assert_eq!(arm.robot.dof(), 7, "the Panda");
        assert!(
            (s.view.e_m_c.translation.vector.z - 0.1).abs() < 1e-15,
            "eMc of [camera]"
        );
        let s = servod_settings(None, Some("gantry6"), None, None).expect("a flag");
        assert_eq!(
            s.view.robots.configured().map(|c| c.code),
            Some(RobotCode::Gantry6),
            "--robot alone"
        );
        assert_eq!(
            s.view.e_m_c,
            kinematics::Viper850::e_m_c_default(),
            "servod's default eMc without a file"
        );
    }

    #[test]
    fn a_bad_robot_is_refused_at_start_up_with_what_is_wrong() {
        let spec = format!("urdf:{}", panda_path());
        let e = servod_settings(None, Some(&spec), Some("panda_link0"), None)
            .expect_err("no tip")
            .to_string();
        assert!(e.contains("tip_link"), "names the missing key: {e}");
        let e = servod_settings(None, Some(&spec), Some("panda_link0"), Some("nope"))
            .expect_err("unknown tip");
        assert!(format!("{e:#}").contains("nope"), "names the link: {e:#}");
        let e = servod_settings(None, Some("kuka"), None, None).expect_err("unknown robot");
        assert!(
            e.to_string().contains("urdf:FILE"),
            "lists the choices: {e}"
        );
    }

    #[test]
    fn samples_of_another_robot_are_warned_about_once_and_not_drawn() {
        let spec = format!("urdf:{}", panda_path());
        let s = servod_settings(None, Some(&spec), Some("panda_link0"), Some("panda_link8"))
            .expect("the Panda");
        let viper = JointState {
            robot: RobotCode::ViperS850.code(),
            n_joints: 6,
            ..JointState::default()
        };
        let panda = JointState {
            robot: RobotCode::Urdf.code(),
            n_joints: 7,
            ..JointState::default()
        };
        let watch = ArmWatch::default();
        let outcome = |j: &JointState| s.view.robots.for_sample(Some(j)).map(|_| ());
        assert!(outcome(&viper).is_err(), "a Viper sample is not drawn");
        let (warn, line) = watch.observe(outcome(&viper)).expect("a warning");
        assert!(warn, "a warning, not a note");
        for part in ["viper-s850", "panda.urdf", "--config"] {
            assert!(line.contains(part), "the warning names {part}: {line}");
        }
        assert_eq!(watch.observe(outcome(&viper)), None, "said once");
        let (warn, _) = watch.observe(outcome(&panda)).expect("a note");
        assert!(!warn, "drawing again is no warning");
        assert_eq!(
            watch.observe(Err(ArmMismatch::NoJointSample)),
            None,
            "no sample yet: silent"
        );
    }
}
