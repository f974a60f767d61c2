//! What several scenarios share: the run options, the gantry plant, an
//! IBVS task, and how the reports word an outcome.

use kinematics::nalgebra::Isometry3;
use kinematics::twist;
use servo::task::{TaskConfig, TaskKind};
use sim_plant::PlantConfig;
use std::path::PathBuf;

/// How to run a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Run the small sample (tests, CI) instead of the full experiment.
    pub quick: bool,
    /// Output folder (created); CSV, PNG and report.md go there.
    pub out_dir: PathBuf,
    /// Worker threads of sweeps.
    pub threads: usize,
    /// Show a progress bar (the caller checks that stderr is a terminal).
    pub progress: bool,
}

impl RunOptions {
    /// Quick run into `out_dir`, no progress bar, two threads.
    pub fn quick(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            quick: true,
            out_dir: out_dir.into(),
            threads: 2,
            progress: false,
        }
    }
}

/// Degrees → radians.
pub(crate) fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// The gantry (`kinematics::Gantry6`) at `q0` with its camera at the wrist
/// centre (eMc = I), as Marchand 1996 and the Kermorgant papers mount it.
pub(crate) fn gantry_plant(q0: &[f64]) -> PlantConfig {
    let mut plant = PlantConfig {
        robot: "gantry6".into(),
        q0: Some(q0[..6].to_vec()), // the gantry has 6 joints
        ..PlantConfig::default()
    };
    plant.camera.e_t_c_m = [0.0; 3];
    plant.camera.e_thetau_c_rad = [0.0; 3];
    plant
}

/// `plant` stepped every `period_s` instead of 1 ms (sweeps, the 2-D
/// robot's iteration), its watchdog 2.5 periods so that no step trips it.
pub(crate) fn with_period(mut plant: PlantConfig, period_s: f64) -> PlantConfig {
    plant.period_s = period_s;
    plant.watchdog_s = 2.5 * period_s;
    plant
}

/// IBVS of the target's points, the desired pose `depth_m` straight ahead
/// and facing the camera; every point required, no constraint rows.
pub(crate) fn ibvs_task(e_m_c: Isometry3<f64>, depth_m: f64) -> TaskConfig {
    TaskConfig {
        kind: TaskKind::Ibvs,
        e_m_c,
        cd_m_o: twist::pose([0.0, 0.0, depth_m], [0.0; 3]),
        min_visible_points: 0,
        visibility_constraints: false,
        eye_to_hand_constraints: false,
    }
}

/// "converged" or "not converged": how the reports word a run's outcome.
pub(crate) fn converged_text(converged: bool) -> &'static str {
    if converged {
        "converged"
    } else {
        "not converged"
    }
}
