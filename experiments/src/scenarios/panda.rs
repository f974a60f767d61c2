//! The redundancy schemes on a 7-joint arm (issue 15): the Franka Panda
//! from its shipped URDF (`robots/panda/panda.urdf`, `panda_link0` →
//! `panda_link8`) with its shipped camera mount (`robots/panda/servod.toml`),
//! 4-point IBVS (8 features, rank 6: one redundant DOF), from a start near
//! a joint limit. The target is turned about the optical axis, so the
//! straight IBVS motion winds the flange joint q7 further towards its upper
//! limit:
//!
//! - `classic` (q̇ = −λ J⁺e, no avoidance) takes the minimum-norm share of
//!   the rotation on q7 and runs it into its limit;
//! - `gpm` (Marchand 1996, activation thresholds, eq. 15–18) moves the arm
//!   along the one free direction I − W⁺W;
//! - `directional` (Mansard 2005, joint-limit cost, eq. 27–29) also uses the
//!   directions along which the error does not grow;
//! - `weighted` (Kermorgant 2014) stacks the joints under the task as
//!   constraints whose weights rise in their activation band (eq. 41–43).
//!
//! Everything runs on `Sim` (the plant, with the URDF's hard limits and
//! speeds, and the daemon's controller), in lockstep at 1 kHz.

use super::kermorgant2011::{run_sim, write_traces, SimRun};
use super::setup::{converged_text, ibvs_task, RunOptions};
use crate::figures::{save_into, Panel, Series};
use crate::report::{fmt, Comparison, Report, Verdict};
use crate::sim::SimConfig;
use kinematics::nalgebra::Isometry3;
use kinematics::{twist, MAX_DOF};
use sim_plant::PlantConfig;
use std::path::PathBuf;

pub const JOINT_LIMITS: &str = "panda-joint-limits";

/// The schemes compared, in the order of the report.
pub const SCHEMES: [&str; 4] = ["classic", "gpm", "directional", "weighted"];
/// Joints of the Panda.
pub const DOF: usize = 7;

/// Where a run starts: the joints, and the target in the initial camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    pub q0: [f64; MAX_DOF],
    pub c_t_o_m: [f64; 3],
    pub c_thetau_o_rad: [f64; 3],
}

/// The experiment's start: Franka's ready pose with the flange joint q7
/// wound to 0.35 rad (6 % of its range) below its upper limit 2.8973 rad,
/// inside the activation bands of every scheme (10 % of the range); the
/// target 0.6 m ahead, turned by 50° about the optical axis (the desired
/// pose faces it 0.5 m ahead: the camera turns by +50° about its axis, the
/// flange with it).
pub const START: Start = Start {
    q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 2.55],
    c_t_o_m: [0.02, -0.03, 0.6],
    c_thetau_o_rad: [0.05, -0.05, 0.8727],
};
/// Desired target distance, m.
pub const DEPTH_M: f64 = 0.5;
/// Gain λ of every scheme, 1/s.
pub const LAMBDA: f64 = 0.5;
/// Amplitude β of `gpm`'s threshold cost (eq. 16): its gradient is
/// β s/Δq, and the Panda's ranges (up to 5.8 rad) make the paper's 0.4 a
/// push of a few hundredths of a rad/s.
pub const GPM_BETA: f64 = 50.0;
/// Gain of `directional`'s joint-limit force (eq. 27), rad/s.
pub const K_JOINT: f64 = 20.0;
/// Convergence: RMS image error below this for 50 ticks, px.
pub const CONVERGED_PX: f64 = 0.5;
/// Longest run, s.
pub const MAX_TIME_S: f64 = 40.0;

/// The shipped Panda: `robots/panda` of this source tree.
pub fn panda_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("robots")
        .join("panda")
}

/// The robot and camera mount of `robots/panda/servod.toml`, as servod
/// reads them: (robot spec, base link, tip link, eMc).
pub struct Mount {
    pub robot: String,
    pub base_link: String,
    pub tip_link: String,
    pub e_m_c: Isometry3<f64>,
}

/// Reads the shipped mount through servod's own configuration loader.
pub fn mount() -> anyhow::Result<Mount> {
    let path = panda_dir().join("servod.toml");
    let problems = |p: Vec<daemon::config::ConfigProblem>| {
        let text: Vec<String> = p.iter().map(ToString::to_string).collect();
        anyhow::anyhow!("{}: {}", path.display(), text.join("; "))
    };
    let resolved = daemon::config::load(&path)
        .map_err(problems)?
        .resolve()
        .map_err(problems)?;
    let choice = resolved
        .robot
        .ok_or_else(|| anyhow::anyhow!("{}: names no robot", path.display()))?;
    let link =
        |l: Option<String>, key| l.ok_or_else(|| anyhow::anyhow!("{}: no {key}", path.display()));
    Ok(Mount {
        robot: choice.spec.to_string(),
        base_link: link(choice.base_link, "base_link")?,
        tip_link: link(choice.tip_link, "tip_link")?,
        e_m_c: resolved.task.e_m_c,
    })
}

/// One scheme's run from a start and a target placement.
pub fn config(scheme: &str, mount: &Mount, start: &Start) -> SimConfig {
    let mut plant = PlantConfig {
        robot: mount.robot.clone(),
        base_link: Some(mount.base_link.clone()),
        tip_link: Some(mount.tip_link.clone()),
        q0: Some(start.q0[..DOF].to_vec()),
        ..PlantConfig::default()
    };
    let t = mount.e_m_c.translation.vector;
    let tu = twist::thetau(&mount.e_m_c.rotation.to_rotation_matrix());
    plant.camera.e_t_c_m = [t.x, t.y, t.z];
    plant.camera.e_thetau_c_rad = [tu.x, tu.y, tu.z];
    plant.fixed_camera.enabled = false;
    plant.target.c_t_o_m = start.c_t_o_m;
    plant.target.c_thetau_o_rad = start.c_thetau_o_rad;
    let mut cfg = SimConfig::new(scheme).param("lambda", LAMBDA);
    cfg = match scheme {
        "gpm" => cfg.choice("cost", "thresholds").param("beta", GPM_BETA),
        "directional" => cfg.choice("cost", "joint_limits").param("k_joint", K_JOINT),
        // The joints as constraints all along (no fading near the goal).
        "weighted" => cfg.choice("gain", "constant").choice("progress", "off"),
        _ => cfg,
    };
    cfg.plant = plant;
    cfg.task = ibvs_task(mount.e_m_c, DEPTH_M);
    cfg
}

/// One scheme's run and what the report reads from it.
#[derive(Debug, Clone)]
pub struct SchemeRun {
    pub scheme: &'static str,
    pub run: SimRun,
    /// Smallest distance of each joint to its nearest limit over the run,
    /// fraction of its range (0: at the limit).
    pub min_distance: [f64; DOF],
    /// Largest rank of the projector (gpm: I − W⁺W, directional: P_z).
    pub max_projector_rank: f64,
}

impl SchemeRun {
    fn new(scheme: &'static str, run: SimRun) -> Self {
        let min_distance = std::array::from_fn(|i| {
            run.trace
                .column(&format!("limit_distance{}", i + 1))
                .iter()
                .fold(f64::INFINITY, |m, d| m.min(*d))
        });
        let max_projector_rank = run
            .trace
            .column("projector_rank")
            .iter()
            .fold(0.0f64, |m, r| m.max(*r));
        Self {
            scheme,
            run,
            min_distance,
            max_projector_rank,
        }
    }

    /// The joint (0-based) that came closest to a limit, and its distance.
    pub fn closest_joint(&self) -> (usize, f64) {
        self.min_distance
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |b, (i, d)| if d < b.1 { (i, d) } else { b },
            )
    }
}

/// The four runs.
#[derive(Debug, Clone)]
pub struct JointLimitRuns {
    pub runs: Vec<SchemeRun>,
}

impl JointLimitRuns {
    pub fn get(&self, scheme: &str) -> &SchemeRun {
        self.runs
            .iter()
            .find(|r| r.scheme == scheme)
            .unwrap_or(&self.runs[0])
    }
}

/// Runs every scheme from `START` (the quick form is the same four runs).
pub fn joint_limits(quick: bool) -> anyhow::Result<JointLimitRuns> {
    let _ = quick;
    runs_from(&mount()?, &START)
}

/// Every scheme from `start`.
pub fn runs_from(mount: &Mount, start: &Start) -> anyhow::Result<JointLimitRuns> {
    let runs = SCHEMES
        .iter()
        .map(|&scheme| {
            let cfg = config(scheme, mount, start);
            run_sim(scheme, cfg, MAX_TIME_S, CONVERGED_PX, 10).map(|r| SchemeRun::new(scheme, r))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(JointLimitRuns { runs })
}

/// Per-joint distances in % of the range, "q1 12.3, …".
fn distances_text(d: &[f64; DOF]) -> String {
    d.iter()
        .enumerate()
        .map(|(i, v)| format!("q{} {}", i + 1, fmt(100.0 * v, 1)))
        .collect::<Vec<_>>()
        .join(", ")
}

pub(crate) fn joint_limits_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = joint_limits(opts.quick)?;
    let m = mount()?;
    let t = m.e_m_c.translation.vector;
    r.setup.push(format!(
        "robot: Franka Panda from robots/panda/panda.urdf ({} → {}, 7 joints, the file's hard limits and speeds), camera of robots/panda/servod.toml (eMc: ({:.2}, {:.2}, {:.2}) m from the flange, optical axis along its z), 640 × 480 px; plant at 1 kHz in lockstep",
        m.base_link, m.tip_link, t.x, t.y, t.z
    ));
    let classic = runs.get("classic");
    let (lo, hi) = (classic.run.q_min[6], classic.run.q_max[6]);
    r.setup.push(format!(
        "start q = ({}) rad: Franka's ready pose with q7 {:.2} rad below its upper limit {hi:.4} rad ({:.0} % of its range, inside every activation band)",
        START.q0[..DOF].iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(", "),
        hi - START.q0[6],
        100.0 * (hi - START.q0[6]) / (hi - lo)
    ));
    r.setup.push(format!(
        "task: 4-point IBVS of a 0.2 m square (8 features, rank 6: one redundant DOF), target {:.2} m ahead turned by {:.0}° about the optical axis, desired pose {DEPTH_M} m ahead facing it; λ = {LAMBDA} 1/s for every scheme; converged below {CONVERGED_PX} px; at most {MAX_TIME_S} s",
        START.c_t_o_m[2],
        START.c_thetau_o_rad[2].to_degrees()
    ));
    r.setup.push(format!(
        "gpm: activation thresholds (eq. 15–18, ρ = 0.1, β = {GPM_BETA}); directional: joint-limit cost (eq. 29, ρ = 0.1), k_joint = {K_JOINT} rad/s; weighted: the joints as constraints, minimal weights (eq. 42–43, ρ = 10 %, ρ_a = 5 %), constant gain, no progress parameter"
    ));
    let all: Vec<&SimRun> = runs.runs.iter().map(|s| &s.run).collect();
    write_traces(r, &opts.out_dir, &all)?;
    let (k, _) = classic.closest_joint();
    r.compare(Comparison::new(
        "classic (no avoidance): a joint reaches its hard limit",
        "yes: J⁺ takes no account of the limits",
        format!(
            "q{} at its limit (plant stop: {}), {}, final error {} px in {:.1} s",
            k + 1,
            if classic.run.limit_hit { "yes" } else { "no" },
            converged_text(classic.run.converged),
            fmt(classic.run.final_error_px, 2),
            classic.run.time_s
        ),
        Verdict::reproduced_if(classic.run.limit_hit),
        "the plant stops the joint at its limit and keeps moving the others, so the task may still finish on six joints",
    ));
    for s in &runs.runs[1..] {
        let (j, d) = s.closest_joint();
        let ok = !s.run.limit_hit && s.run.converged;
        r.compare(Comparison::new(
            format!("{}: limit avoided, task completed", s.scheme),
            "yes",
            format!(
                "{}, {} in {:.1} s (final error {} px); closest: q{} at {} % of its range",
                if s.run.limit_hit {
                    "limit reached"
                } else {
                    "no limit reached"
                },
                converged_text(s.run.converged),
                s.run.time_s,
                fmt(s.run.final_error_px, 2),
                j + 1,
                fmt(100.0 * d, 1)
            ),
            Verdict::reproduced_if(ok),
            "",
        ));
    }
    for s in &runs.runs {
        r.compare(Comparison::new(
            format!(
                "{}: smallest distance to a limit per joint (% of range)",
                s.scheme
            ),
            "—",
            distances_text(&s.min_distance),
            Verdict::NoPaperValue,
            "",
        ));
    }
    let gpm = runs.get("gpm");
    r.compare(Comparison::new(
        "gpm: rank of I − W⁺W (7 joints, rank-6 task)",
        "1",
        format!("max {:.0}", gpm.max_projector_rank),
        Verdict::reproduced_if(gpm.max_projector_rank == 1.0),
        "",
    ));
    let dir = runs.get("directional");
    r.compare(Comparison::new(
        "directional: rank of P_z while the error is not zero",
        "> 1 (more than the one redundant direction)",
        format!("max {:.0}", dir.max_projector_rank),
        Verdict::reproduced_if(dir.max_projector_rank > 1.0),
        "",
    ));
    figures(r, opts, &runs, k)
}

/// Joint `i` of a run normalized to [−1, 1] over its limits, against time.
fn normalized(label: &str, s: &SchemeRun, i: usize) -> Series {
    Series::new(label, s.run.trace.column("t_s"), s.run.normalized_joint(i))
}

fn figures(
    r: &mut Report,
    opts: &RunOptions,
    runs: &JointLimitRuns,
    k: usize,
) -> anyhow::Result<()> {
    let mut a = Panel::new(
        &format!("(a) q{} normalized to its limits", k + 1),
        "t (s)",
        "",
    )
    .hline(1.0)
    .hline(0.8)
    .y_range(0.5, 1.05);
    let mut b = Panel::new("(b) image error", "t (s)", "px");
    let mut c = Panel::new("(c) closest joint to a limit", "t (s)", "% of range");
    for (color, s) in runs.runs.iter().enumerate() {
        a = a.with(normalized(s.scheme, s, k).color(color));
        b = b.with(Series::over_time(s.scheme, &s.run.trace, "error_px").color(color));
        let t = s.run.trace.column("t_s");
        let cols: Vec<Vec<f64>> = (1..=DOF)
            .map(|i| s.run.trace.column(&format!("limit_distance{i}")))
            .collect();
        let closest: Vec<f64> = (0..t.len())
            .map(|row| 100.0 * cols.iter().map(|c| c[row]).fold(f64::INFINITY, f64::min))
            .collect();
        c = c.with(Series::new(s.scheme, t, closest).color(color));
    }
    a.legend = true;
    let w = runs.get("weighted");
    let mut d = Panel::new("(d) weighted: joint weights", "t (s)", "h");
    for i in 1..=DOF {
        let h = format!("h{i}");
        d = d.with(Series::over_time(format!("q{i}"), &w.run.trace, &h));
    }
    save_into(
        r,
        &opts.out_dir,
        "joint_limits.png",
        &format!("(a) q{} normalized to its limits (1: the limit, 0.8: activation) with every scheme; (b) image error; (c) smallest distance of any joint to its limits; (d) the joint weights of weighted", k + 1),
        &[a, b, c, d],
        2,
    )?;
    let panels: Vec<Panel> = runs
        .runs
        .iter()
        .map(|s| {
            let mut p = Panel::new(
                &format!("{}: joints normalized to their limits", s.scheme),
                "t (s)",
                "",
            )
            .y_range(-1.05, 1.05)
            .hline(-1.0)
            .hline(1.0);
            for i in 0..DOF {
                p = p.with(normalized(&format!("q{}", i + 1), s, i));
            }
            p
        })
        .collect();
    save_into(
        r,
        &opts.out_dir,
        "joints.png",
        "Every joint of every run, normalized to its limits (±1)",
        &panels,
        2,
    )
}
