//! What `servoctl demo` decided to start (`DemoPlan`, made by
//! `demo::plan`), and where the shipped files it gives the processes are.

use anyhow::Result;
use client::rpc::Refused;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Validated options of a demo run.
#[derive(Debug, Clone)]
pub struct DemoPlan {
    pub scheme: String,
    pub servod: PathBuf,
    pub viper_sim: PathBuf,
    pub config: Option<PathBuf>,
    pub plant_config: Option<PathBuf>,
    /// c*Mo: translation m, θu rad.
    pub target: [f64; 6],
    pub timeout: Duration,
    pub threshold_px: f64,
    pub settle: Duration,
    /// `--robot …` arguments for both servod and viper-sim (empty: the Viper).
    pub robot_args: Vec<String>,
    /// Arguments for viper-sim only (the start pose of the arm).
    pub plant_extra: Vec<String>,
    /// Where the children's logs go, and whether we made (and may remove) it.
    pub log_dir: PathBuf,
    pub log_dir_is_temporary: bool,
    /// `--camera rendered`: servod-vision, started between servod and the plant.
    pub vision: Option<PathBuf>,
    /// `--robot franka-sim`: franka-sim, franka-plant and the virtual
    /// camera instead of viper-sim.
    pub franka: Option<FrankaSimPlan>,
}

/// What the franka-sim demo starts besides servod.
#[derive(Debug, Clone)]
pub struct FrankaSimPlan {
    pub server: PathBuf,
    pub franka_plant: PathBuf,
    pub camera: PathBuf,
    pub servod_config: PathBuf,
    pub camera_config: PathBuf,
    pub mjcf: PathBuf,
}

/// A shipped file (`robots/…`): in the source tree servoctl was built
/// from, else beside the servoctl binary.
pub fn shipped_file(relative: &str) -> Result<PathBuf> {
    let built = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(relative);
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join(relative)));
    [Some(built.clone()), beside.clone()]
        .into_iter()
        .flatten()
        .find(|p| p.is_file())
        .ok_or_else(|| {
            Refused::local(format!(
                "{relative} is neither at {} nor at {}: run servoctl from its source tree, or install the shipped files beside it",
                built.display(),
                beside.map_or_else(|| "(no executable path)".into(), |p| p.display().to_string()),
            ))
            .into()
        })
}
