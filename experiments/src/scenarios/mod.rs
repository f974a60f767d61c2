//! The papers' experiments as named, versioned scenarios, one module per
//! paper. Each scenario runs in lockstep in-process (the plant and the
//! control laws of the daemon, no IPC) and writes, to its output folder, a
//! CSV of every logged signal, PNG figures in the style of the paper's, and
//! a `report.md` with the paper's numbers beside the measured ones.
//!
//! `all()` lists them; `find(name)` looks one up; `Scenario::run` runs it.
//! The `--quick` form (`RunOptions::quick`) runs a small sample, for tests
//! and CI. The typed results of each scenario (`marchand1996::point` …) are
//! public so that tests assert on behaviour, not on text.

pub mod kermorgant2011;
pub mod kermorgant2014;
pub mod mansard2005;
pub mod marchand1996;
pub mod rig;
pub mod sweep;
pub mod trace;

use crate::report::Report;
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
    pub summary: &'static str,
    run: fn(&RunOptions) -> anyhow::Result<Report>,
}

impl Scenario {
    /// Runs the scenario, writes its files and `report.md`, returns the report.
    pub fn run(&self, opts: &RunOptions) -> anyhow::Result<Report> {
        std::fs::create_dir_all(&opts.out_dir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", opts.out_dir.display()))?;
        let start = Instant::now();
        let mut report = (self.run)(opts)?;
        report.elapsed_s = start.elapsed().as_secs_f64();
        report.write_markdown(&opts.out_dir)?;
        Ok(report)
    }
}

const MARCHAND: &str = "E. Marchand, F. Chaumette, A. Rizzo, \"Using the task function approach to avoid robot joint limits and kinematic singularities in visual servoing\", IROS 1996";
const MANSARD: &str = "N. Mansard, F. Chaumette, \"Directional redundancy: a new approach of the redundancy formalism\", CDC-ECC 2005";
const KERMORGANT11: &str = "O. Kermorgant, F. Chaumette, \"Avoiding joint limits with a low-level fusion scheme\", IROS 2011";
const KERMORGANT14: &str = "O. Kermorgant, F. Chaumette, \"Dealing with constraints in sensor-based robot control\", IEEE T-RO 30(1), 2014";

static SCENARIOS: &[Scenario] = &[
    Scenario {
        name: "marchand1996-point",
        version: 1,
        paper: MARCHAND,
        summary: "gantry, 1 image point (2 DOF, 4 redundant) from Table 1's start: position spec., velocity spec., activation thresholds",
        run: marchand1996::point_scenario,
    },
    Scenario {
        name: "marchand1996-object",
        version: 1,
        paper: MARCHAND,
        summary: "gantry from Table 2's start (q5 = 90°): no avoidance stalls, thresholds + K/det converges",
        run: marchand1996::object_scenario,
    },
    Scenario {
        name: "mansard2005-full-rank",
        version: 1,
        paper: MANSARD,
        summary: "6-DOF IBVS near a joint limit: GPM ends in the limit, directional converges; rank of P_z",
        run: mansard2005::full_rank_scenario,
    },
    Scenario {
        name: "mansard2005-occlusion",
        version: 1,
        paper: MANSARD,
        summary: "4-DOF task (centre, distance, rotation) with an occluder crossing: classical vs directional projector",
        run: mansard2005::occlusion_scenario,
    },
    Scenario {
        name: "kermorgant2011-rotation",
        version: 1,
        paper: KERMORGANT11,
        summary: "gantry, 4-point IBVS, 110° about the optical axis: no avoidance, one limit, two limits",
        run: kermorgant2011::rotation_scenario,
    },
    Scenario {
        name: "kermorgant2011-sweep",
        version: 1,
        paper: KERMORGANT11,
        summary: "space-filling set of 690 initial poses, strict avoidance: direct convergences, local minima, escapes",
        run: kermorgant2011::sweep_scenario,
    },
    Scenario {
        name: "kermorgant2011-viper",
        version: 1,
        paper: KERMORGANT11,
        summary: "Viper s850, 150° about z and a complex motion from unsafe joints, progress parameter",
        run: kermorgant2011::viper_scenario,
    },
    Scenario {
        name: "kermorgant2014-wall",
        version: 1,
        paper: KERMORGANT14,
        summary: "2-D Cartesian robot: wall and minimal weight (h_min = 1), corridor with and without the adaptive gain",
        run: kermorgant2014::wall_scenario,
    },
    Scenario {
        name: "kermorgant2014-sweep",
        version: 1,
        paper: KERMORGANT14,
        summary: "PBVS + eye-in-hand / eye-to-hand visibility + joints (96 features) over 100 × 99 pose pairs",
        run: kermorgant2014::sweep_scenario,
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
