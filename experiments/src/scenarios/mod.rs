//! The papers' experiments as named, versioned scenarios, one module per
//! paper. Each scenario runs in lockstep in-process (the plant and the
//! control laws of the daemon, no IPC) and writes, to its output folder, a
//! CSV of every logged signal, PNG figures in the style of the paper's, and
//! a `report.md` with the paper's numbers beside the measured ones.
//!
//! `all()` lists them; `find(name)` looks one up; `Scenario::run` runs it,
//! giving the scenario's function a `Report` titled from the table to fill
//! in. The set-ups several papers share (the gantry plant, an IBVS task) and
//! the run options are in `setup`.
//! The `--quick` form (`RunOptions::quick`) runs a small sample, for tests
//! and CI. The typed results of each scenario (`marchand1996::point` …) are
//! public so that tests assert on behaviour, not on text.

pub mod camera_rate;
pub mod kermorgant2011;
pub mod kermorgant2014;
pub mod mansard2005;
pub mod marchand1996;
pub mod panda;
pub mod rig;
pub mod setup;
pub mod sweep;
pub mod trace;

use crate::report::Report;
pub use setup::RunOptions;
use std::time::Instant;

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
const CAMERA_RATE: &str = "servoing on a camera slower than the arm (issue 23): Corke & Good 1996 (feed-forward over a velocity loop), DLR's asynchronous vision and control, ViSP's one velocity per image";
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
    Scenario {
        name: camera_rate::CAMERA_RATE,
        version: 1,
        title: "servoing at 1 kHz on a camera at 60 Hz / 20 ms and 30 Hz / 40 ms: hold-last, latency compensation, prediction",
        paper: CAMERA_RATE,
        summary: "Viper and Panda, classic and weighted; exact, 60 Hz / 20 ms, 30 Hz / 40 ms; hold-last, compensation, prediction: convergence, overshoot, velocity steps, largest stable λ",
        run: camera_rate::camera_rate_scenario,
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
