//! The papers' experiments as named, versioned scenarios, one module per
//! paper. Each scenario runs in lockstep in-process (the plant and the
//! control laws of the daemon, no IPC) and writes, to its output folder, a
//! CSV of every logged signal, PNG figures in the style of the paper's, and
//! a `report.md` with the paper's numbers beside the measured ones.
//!
//! `all()` lists them; `find(name)` looks one up; `Scenario::run` runs it,
//! giving the scenario's function a `Report` titled from the table to fill
//! in. The set-ups several papers share (the gantry plant, an IBVS task) are
//! at the end of this module.
//! The `--quick` form (`RunOptions::quick`) runs a small sample, for tests
//! and CI. The typed results of each scenario (`marchand1996::point` …) are
//! public so that tests assert on behaviour, not on text.

pub mod kermorgant2011;
pub mod kermorgant2014;
pub mod mansard2005;
pub mod marchand1996;
pub mod panda;
pub mod rig;
pub mod sweep;
pub mod trace;

use crate::report::Report;
use kinematics::nalgebra::Isometry3;
use kinematics::twist;
use servo::task::{TaskConfig, TaskKind};
use sim_plant::PlantConfig;
use std::path::PathBuf;
use std::time::Instant;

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

/// One named, versioned experiment.
pub struct Scenario {
    pub name: &'static str,
    /// Bumped whenever the set-up changes what the scenario measures.
    pub version: u32,
    pub paper: &'static str,
    /// Title of its report.
    pub title: &'static str,
    pub summary: &'static str,
    /// Fills in the report: set-up, CSVs, comparisons, figures.
    run: fn(&RunOptions, &mut Report) -> anyhow::Result<()>,
}

impl Scenario {
    /// Runs the scenario, writes its files and `report.md`, returns the report.
    pub fn run(&self, opts: &RunOptions) -> anyhow::Result<Report> {
        std::fs::create_dir_all(&opts.out_dir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", opts.out_dir.display()))?;
        let mut report = Report::new(self.name, self.version, self.title, self.paper, opts.quick);
        let start = Instant::now();
        (self.run)(opts, &mut report)?;
        report.elapsed_s = start.elapsed().as_secs_f64();
        report.write_markdown(&opts.out_dir)?;
        Ok(report)
    }
}

const MARCHAND: &str = "E. Marchand, F. Chaumette, A. Rizzo, \"Using the task function approach to avoid robot joint limits and kinematic singularities in visual servoing\", IROS 1996";
const MANSARD: &str = "N. Mansard, F. Chaumette, \"Directional redundancy: a new approach of the redundancy formalism\", CDC-ECC 2005";
const KERMORGANT11: &str = "O. Kermorgant, F. Chaumette, \"Avoiding joint limits with a low-level fusion scheme\", IROS 2011";
const PANDA: &str = "the redundancy schemes of Marchand 1996, Mansard 2005 and Kermorgant 2014 on a 7-joint arm (issue 15; no paper has this experiment)";
const KERMORGANT14: &str = "O. Kermorgant, F. Chaumette, \"Dealing with constraints in sensor-based robot control\", IEEE T-RO 30(1), 2014";

static SCENARIOS: &[Scenario] = &[
    Scenario {
        name: marchand1996::POINT,
        version: 1,
        title: "positioning with respect to a point (Table 1, Fig. 3–5)",
        paper: MARCHAND,
        summary: "gantry, 1 image point (2 DOF, 4 redundant) from Table 1's start: position spec., velocity spec., activation thresholds",
        run: marchand1996::point_scenario,
    },
    Scenario {
        name: marchand1996::OBJECT,
        version: 1,
        title: "joint limits and singularity avoidance (Table 2, Fig. 6–7)",
        paper: MARCHAND,
        summary: "gantry from Table 2's start (q5 = 90°): no avoidance stalls, thresholds + K/det converges",
        run: marchand1996::object_scenario,
    },
    Scenario {
        name: mansard2005::FULL_RANK,
        version: 1,
        title: "full-rank main task near a joint limit (§V-A, Fig. 2–3)",
        paper: MANSARD,
        summary: "6-DOF IBVS near a joint limit: GPM ends in the limit, directional converges; rank of P_z",
        run: mansard2005::full_rank_scenario,
    },
    Scenario {
        name: mansard2005::OCCLUSION,
        version: 1,
        title: "4-DOF task with an occluding object crossing (§V-B, Fig. 5–7)",
        paper: MANSARD,
        summary: "4-DOF task (centre, distance, rotation) with an occluder crossing: classical vs directional projector",
        run: mansard2005::occlusion_scenario,
    },
    Scenario {
        name: kermorgant2011::ROTATION,
        version: 1,
        title: "behaviour of joints and weights, 110° about the optical axis (§IV-A, Fig. 3)",
        paper: KERMORGANT11,
        summary: "gantry, 4-point IBVS, 110° about the optical axis: no avoidance, one limit, two limits",
        run: kermorgant2011::rotation_scenario,
    },
    Scenario {
        name: kermorgant2011::SWEEP,
        version: 1,
        title: "exhaustive runs from a space-filling set of initial positions (§IV-B)",
        paper: KERMORGANT11,
        summary: "space-filling set of 690 initial poses, strict avoidance: direct convergences, local minima, escapes",
        run: kermorgant2011::sweep_scenario,
    },
    Scenario {
        name: kermorgant2011::VIPER,
        version: 1,
        title: "Viper s850: pure rotation and complex motion from unsafe joint positions (§V, Fig. 5–6)",
        paper: KERMORGANT11,
        summary: "Viper s850, 150° about z and a complex motion from unsafe joints, progress parameter",
        run: kermorgant2011::viper_scenario,
    },
    Scenario {
        name: kermorgant2014::WALL,
        version: 1,
        title: "2-D Cartesian robot: minimal weight at a wall, oscillations in a corridor (Fig. 5, 9)",
        paper: KERMORGANT14,
        summary: "2-D Cartesian robot: wall and minimal weight (h_min = 1), corridor with and without the adaptive gain",
        run: kermorgant2014::wall_scenario,
    },
    Scenario {
        name: kermorgant2014::SWEEP,
        version: 1,
        title: "exhaustive servoings between pose pairs, with and without visibility constraints (§V-F)",
        paper: KERMORGANT14,
        summary: "PBVS + eye-in-hand / eye-to-hand visibility + joints (96 features) over 100 × 99 pose pairs",
        run: kermorgant2014::sweep_scenario,
    },
    Scenario {
        name: panda::JOINT_LIMITS,
        version: 1,
        title: "Franka Panda (7 joints, URDF): 4-point IBVS from a start near a joint limit",
        paper: PANDA,
        summary: "Panda from its URDF, 6-DOF task and one redundant DOF, q7 near its limit: classic hits it, gpm, directional and weighted avoid it",
        run: panda::joint_limits_scenario,
    },
];

/// Every scenario, in the order of the issue.
pub fn all() -> &'static [Scenario] {
    SCENARIOS
}

/// The scenario of that name.
pub fn find(name: &str) -> Option<&'static Scenario> {
    SCENARIOS.iter().find(|s| s.name == name)
}

/// The names, comma-separated (for error messages).
pub fn names() -> String {
    SCENARIOS
        .iter()
        .map(|s| s.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Degrees → radians.
pub(crate) fn deg(d: f64) -> f64 {
    d.to_radians()
}

// ---------------------------------------------- set-ups shared by papers ---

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
