//! Kermorgant & Chaumette 2011: joint-limit avoidance by low-level fusion
//! (`fusion`): the joints are added to the main task as features whose
//! weights rise from zero when they leave their safe interval.
//!
//! - `rotation` (§IV-A, Fig. 3): the 6-DOF gantry, 4-point IBVS, the desired
//!   pose turned by 110° about the optical axis, so that IBVS retreats along
//!   the optical axis (joint 1). Run 1 without avoidance (`classic`), run 2
//!   with joint 1's limits narrowed, run 3 with joint 2's narrowed as well;
//!   close-to avoidance (eq. 24).
//! - `sweep` (§IV-B): a space-filling (Halton) design of initial joint
//!   positions with the 4 points in front of the camera, an infinite image
//!   plane, strict avoidance (eq. 25–26): direct convergences, local minima
//!   (Algorithm 1 triggered) and escapes.
//! - `viper` (§V): the Viper s850, a 150° rotation about the optical axis and
//!   a complex motion, from initial positions that are unsafe for several
//!   joints, with desired positions unsafe too (progress parameter, eq. 27).
//!
//! Everything runs on `Sim` (plant + controller + task builder, as the
//! daemon), in lockstep.

use super::sweep::{halton, parallel_map};
use super::trace::{max_abs, numbered, SimLog};
use super::{converged_text, deg, gantry_plant, ibvs_task, with_period, RunOptions};
use crate::figures::{save_into, Panel, Series};
use crate::report::{fmt, Comparison, Report, Table, Verdict};
use crate::sim::{Sim, SimConfig};
use kinematics::nalgebra::{Isometry3, Point3};
use kinematics::{twist, Gantry6, Robot, MAX_DOF};
use sim_plant::PlantConfig;
use std::path::Path;

pub const ROTATION: &str = "kermorgant2011-rotation";
pub const SWEEP: &str = "kermorgant2011-sweep";
pub const VIPER: &str = "kermorgant2011-viper";

/// Gantry start of the rotation runs: the optical axis along +x of the base
/// (q4 = −90°), so the IBVS retreat moves joint 1 down.
pub const GANTRY_Q0: [f64; MAX_DOF] = [0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0];
/// Desired target pose c*Mo of the gantry runs: 0.5 m ahead, facing the camera.
pub const GANTRY_DEPTH_M: f64 = 0.5;
/// Rotation between the initial and desired poses about the optical axis, rad.
pub const ROTATION_RAD: f64 = 110.0 * std::f64::consts::PI / 180.0;
/// Gain λ of the gantry runs, 1/s (not given in the paper).
pub const LAMBDA: f64 = 0.2;
/// Joint speed limits of the gantry simulations (m/s, rad/s): high enough
/// that the plant never saturates the command (the paper's simulations have
/// no speed limit; ViSP's default 0.2 m/s would scale the whole command).
pub const SIM_DQ_MAX: [f64; MAX_DOF] = [2.0, 2.0, 2.0, 6.0, 6.0, 6.0, 0.0];
/// Joint 1's lower limit, as a fraction of the free IBVS retreat.
pub const JOINT1_LIMIT_FRACTION: f64 = 0.8;
/// Convergence: RMS image error below this, px.
pub const CONVERGED_PX: f64 = 0.5;

/// What one servoing of `Sim` measured.
#[derive(Debug, Clone)]
pub struct SimRun {
    pub name: String,
    pub converged: bool,
    pub time_s: f64,
    pub final_error_px: f64,
    pub limit_hit: bool,
    /// Largest joint weight over the run.
    pub max_weight: f64,
    pub max_alpha: f64,
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub trace: Table,
}

impl SimRun {
    /// Values of joint `i` (0-based) normalized to [−1, 1] over its limits.
    pub fn normalized_joint(&self, i: usize) -> Vec<f64> {
        let (lo, hi) = (self.q_min[i], self.q_max[i]);
        self.trace
            .column(&format!("q{}", i + 1))
            .iter()
            .map(|q| 2.0 * (q - lo) / (hi - lo) - 1.0)
            .collect()
    }

    /// Extremes (min, max) of joint `i` over the run.
    pub fn joint_extremes(&self, i: usize) -> (f64, f64) {
        self.trace
            .column(&format!("q{}", i + 1))
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &q| {
                (lo.min(q), hi.max(q))
            })
    }

    /// Weight of joint `i` over the run.
    pub fn weight(&self, i: usize) -> Vec<f64> {
        self.trace.column(&format!("h{}", i + 1))
    }

    /// Last time joint `i`'s weight was non-zero (NaN if never).
    pub fn last_active_s(&self, i: usize) -> f64 {
        let t = self.trace.column("t_s");
        let h = self.weight(i);
        t.iter()
            .zip(&h)
            .rfind(|(_, &w)| w > 0.0)
            .map_or(f64::NAN, |(t, _)| *t)
    }
}

/// Each run's trace as `<name>.csv`, spaces in the name as underscores.
pub fn write_traces(r: &mut Report, dir: &Path, runs: &[&SimRun]) -> anyhow::Result<()> {
    for run in runs {
        let file = format!("{}.csv", run.name.replace(' ', "_"));
        r.write_csv(dir, &file, &run.trace)?;
    }
    Ok(())
}

/// Runs a `Sim` to convergence (or `max_time_s`), logging every `every` ticks
/// and the last one. A solver fault does not end the run.
pub fn run_sim(
    name: &str,
    cfg: SimConfig,
    max_time_s: f64,
    threshold_px: f64,
    every: u64,
) -> anyhow::Result<SimRun> {
    let setup = cfg.plant.joints().map_err(|e| anyhow::anyhow!("{e}"))?;
    let n = setup.dof;
    let k = cfg.plant.target.point_count();
    let r = setup.model.robot();
    let (q_min, q_max) = (r.q_min(), r.q_max());
    let period = cfg.plant.period_s;
    let mut sim = Sim::new(cfg)?;
    let mut log = SimLog::new(n, k, n, every);
    let max_ticks = (max_time_s / period).round() as u64;
    let mut last = None;
    let outcome = sim.run_with(max_ticks, threshold_px, false, |sim, row| {
        log.log(sim, row);
        last = Some(*row);
    });
    if let Some(row) = last {
        log.push(&sim, &row);
    }
    Ok(SimRun {
        name: name.into(),
        converged: outcome.converged,
        time_s: sim.plant.time_s(),
        final_error_px: outcome.final_error_px,
        limit_hit: outcome.limit_hit,
        max_weight: outcome.max_weight,
        max_alpha: outcome.max_alpha,
        q_min,
        q_max,
        trace: log.table,
    })
}

/// The plant and task of the gantry rotation runs.
pub fn gantry_rotation_config(
    scheme: &str,
    q_min: [f64; MAX_DOF],
    q_max: [f64; MAX_DOF],
) -> SimConfig {
    let mut plant = gantry_plant(&GANTRY_Q0);
    plant.fixed_camera.enabled = false;
    plant.target.c_t_o_m = [0.0, 0.0, GANTRY_DEPTH_M];
    plant.target.c_thetau_o_rad = [0.0, 0.0, ROTATION_RAD];
    plant.limits.q_min = Some(q_min[..6].to_vec()); // 6-joint robots
    plant.limits.q_max = Some(q_max[..6].to_vec()); // 6-joint robots
    plant.limits.dq_max = Some(SIM_DQ_MAX[..6].to_vec());
    let task = ibvs_task(Gantry6::e_m_c_default(), GANTRY_DEPTH_M);
    let mut cfg = SimConfig::new(scheme).param("lambda", LAMBDA);
    if scheme == "fusion" {
        cfg = cfg.choice("strategy", "close").choice("progress", "off");
    }
    cfg.plant = plant;
    cfg.task = task;
    cfg
}

/// Wide limits around the gantry start (none is reached by the rotation).
fn wide_limits() -> ([f64; MAX_DOF], [f64; MAX_DOF]) {
    let g = Gantry6::default();
    let mut lo = g.q_min;
    let mut hi = g.q_max;
    lo[4] = deg(-60.0);
    hi[4] = deg(60.0);
    lo[3] = deg(-180.0);
    hi[3] = deg(90.0);
    // The desired pose needs q6 = ±110°: beyond Table 1's ±90°.
    lo[5] = deg(-200.0);
    hi[5] = deg(200.0);
    (lo, hi)
}

/// The three runs of Fig. 3, and the limits they used.
#[derive(Debug, Clone)]
pub struct RotationRuns {
    pub no_avoidance: SimRun,
    pub one_limit: SimRun,
    pub two_limits: SimRun,
    /// Retreat of joint 1 in the free IBVS run, m.
    pub retreat_m: f64,
    /// Excursion of joint 2 in the one-limit run, m.
    pub joint2_excursion_m: f64,
}

/// Runs of §IV-A. The narrowed limits are derived from the free motion as
/// the paper does ("the simulation allows defining the joint limits such
/// that only joints 1 and 2 may reach their limits"): joint 1's lower limit
/// at 80 % of its IBVS retreat (so IBVS passes it), joint 2's safe bound at
/// half of its excursion under avoidance (so it enters its unsafe area).
pub fn rotation(quick: bool) -> anyhow::Result<RotationRuns> {
    let _ = quick;
    let max_t = 80.0;
    let every = 10;
    let (lo, hi) = wide_limits();
    // Each run: to convergence or 80 s, logged every 10 ticks (100 Hz).
    let run = |name: &str, scheme: &str, lo, hi| {
        let cfg = gantry_rotation_config(scheme, lo, hi);
        run_sim(name, cfg, max_t, CONVERGED_PX, every)
    };
    let free = run("free", "classic", lo, hi)?;
    let (q1_lo, _) = free.joint_extremes(0);
    let retreat = GANTRY_Q0[0] - q1_lo;
    let (mut lo1, mut hi1) = (lo, hi);
    let frac: f64 = std::env::var("FRAC")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(JOINT1_LIMIT_FRACTION);
    lo1[0] = GANTRY_Q0[0] - frac * retreat;
    hi1[0] = GANTRY_Q0[0] + 1.2 * retreat;
    let no_avoidance = run("no avoidance", "classic", lo1, hi1)?;
    let one_limit = run("one limit", "fusion", lo1, hi1)?;
    let (q2_lo, q2_hi) = one_limit.joint_extremes(1);
    let up = q2_hi - GANTRY_Q0[1];
    let down = GANTRY_Q0[1] - q2_lo;
    let excursion = up.max(down).max(1e-4);
    // Range R centred on q2(0): safe bound at 0.4 R = excursion / 2.
    let range = 1.25 * excursion;
    let (mut lo2, mut hi2) = (lo1, hi1);
    lo2[1] = GANTRY_Q0[1] - 0.5 * range;
    hi2[1] = GANTRY_Q0[1] + 0.5 * range;
    let two_limits = run("two limits", "fusion", lo2, hi2)?;
    Ok(RotationRuns {
        no_avoidance,
        one_limit,
        two_limits,
        retreat_m: retreat,
        joint2_excursion_m: excursion,
    })
}

/// Where joint `i` of a run ended relative to its activation bound on the
/// side of `lower`: the closest approach as a fraction of the range.
fn closest_to_lower(run: &SimRun, i: usize) -> f64 {
    let (lo, _) = run.joint_extremes(i);
    (lo - run.q_min[i]) / (run.q_max[i] - run.q_min[i])
}

pub(crate) fn rotation_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = rotation(opts.quick)?;
    r.setup.push("robot: 6-DOF gantry (kinematics::Gantry6), camera at the wrist centre, optical axis along +x of the base (q4 = −90°); plant at 1 kHz".into());
    r.setup.push(format!(
        "task: 4-point IBVS (0.2 m square), current interaction matrix, desired pose 0.5 m ahead, initial pose turned by 110° about the optical axis; λ = {LAMBDA} 1/s; converged when the RMS error < {CONVERGED_PX} px"
    ));
    r.setup.push(format!(
        "limits: joint 1's lower limit at 80 % of the free IBVS retreat ({:.3} m); run 3 narrows joint 2 so its safe bound is half its excursion in run 2 ({:.4} m)",
        runs.retreat_m, runs.joint2_excursion_m
    ));
    r.setup.push("fusion: close-to avoidance (eq. 24), ε = 0.2, ρ = 0.1, ρ_a = 0.05, no progress parameter (the desired pose is safe)".into());
    write_traces(
        r,
        &opts.out_dir,
        &[&runs.no_avoidance, &runs.one_limit, &runs.two_limits],
    )?;
    let n = &runs.no_avoidance;
    r.compare(Comparison::new(
        "run 1, no avoidance: joint 1",
        "passes q⁻",
        if n.limit_hit {
            "reaches q⁻ (the plant stops it there)".to_string()
        } else {
            "stays inside".to_string()
        },
        Verdict::reproduced_if(n.limit_hit),
        "the plant never crosses a hard limit: the joint stops at q⁻ instead of passing it",
    ));
    let one = &runs.one_limit;
    let a1 = closest_to_lower(one, 0);
    r.compare(Comparison::new(
        "run 2, one limit: joint 1 stops before q^a⁻ (5 % of the range)",
        "yes",
        format!(
            "closest approach {:.1} % of the range from q⁻, limit {}, {}",
            100.0 * a1,
            if one.limit_hit { "hit" } else { "not hit" },
            converged_text(one.converged)
        ),
        Verdict::graded(
            a1 >= 0.05 && !one.limit_hit && one.converged,
            !one.limit_hit && one.converged,
        ),
        "",
    ));
    r.compare(Comparison::new(
        "run 2: weight of joint 1 back to 0 while still unsafe (C1 → C2)",
        "null at iteration 75 of ~150",
        format!(
            "last non-zero at {:.2} s of {:.2} s",
            one.last_active_s(0),
            one.time_s
        ),
        Verdict::Partly,
        format!("time axis in seconds at λ = {LAMBDA} 1/s; the paper's iteration period and gain are not given"),
    ));
    let two = &runs.two_limits;
    let (q2_lo, q2_hi) = two.joint_extremes(1);
    let zone = |q: f64| {
        let z = servo::weights::Zones::new(two.q_min[1], two.q_max[1], 0.1, 0.05);
        q < z.safe_lower || q > z.safe_upper
    };
    r.compare(Comparison::new(
        "run 3, two limits: joint 2 enters its unsafe area, both avoided",
        "yes",
        format!(
            "joint 2 unsafe: {}, limits {}, {}",
            zone(q2_lo) || zone(q2_hi),
            if two.limit_hit { "hit" } else { "not hit" },
            converged_text(two.converged)
        ),
        Verdict::reproduced_if((zone(q2_lo) || zone(q2_hi)) && !two.limit_hit && two.converged),
        "",
    ));
    r.compare(Comparison::new(
        "run 3: largest joint weight",
        "< 0.02",
        fmt(two.max_weight, 4),
        Verdict::reproduced_if(two.max_weight < 0.02),
        "weights scale with the task Jacobian (normalized image coordinates here, as in ViSP)",
    ));
    rotation_figure(r, &opts.out_dir, &runs)?;
    Ok(())
}

fn rotation_figure(r: &mut Report, dir: &Path, runs: &RotationRuns) -> anyhow::Result<()> {
    let all = [&runs.no_avoidance, &runs.one_limit, &runs.two_limits];
    let mut a = Panel::new("(a) joints 1 (—) and 2 (- -), normalized", "t (s)", "")
        .y_range(-1.05, 1.05)
        .hline(-0.8)
        .hline(-0.9)
        .hline(0.8)
        .hline(0.9);
    let mut b = Panel::new("(b) weights h1 (—), h2 (- -)", "t (s)", "h");
    for (c, run) in all.iter().enumerate() {
        let t = run.trace.column("t_s");
        a = a
            .with(Series::new(run.name.as_str(), t.clone(), run.normalized_joint(0)).color(c + 1))
            .with(
                Series::new("", t.clone(), run.normalized_joint(1))
                    .color(c + 1)
                    .dashed(),
            );
        if c > 0 {
            b = b
                .with(Series::new(run.name.as_str(), t.clone(), run.weight(0)).color(c + 1))
                .with(
                    Series::new("", t.clone(), run.weight(1))
                        .color(c + 1)
                        .dashed(),
                );
        }
    }
    let two = &runs.two_limits.trace;
    let c = Panel::new("(c) run 3: image error", "t (s)", "px").with(Series::over_time(
        "RMS error",
        two,
        "error_px",
    ));
    let mut d = Panel::new("(d) run 3: joint velocities", "t (s)", "m/s, rad/s");
    for i in 1..=6 {
        let dq = format!("dq{i}");
        d = d.with(Series::over_time(dq.as_str(), two, &dq));
    }
    save_into(
        r,
        dir,
        "rotation.png",
        "Fig. 3: (a) joints 1, 2 normalized to their limits (±0.8: safe bounds, ±0.9: activation) without avoidance, with one and two limits; (b) joint weights; (c, d) run 3",
        &[a, b, c, d],
        2,
    )
}

// ---------------------------------------------------------------- sweep ---

/// Desired joint position of the sweep (safe for every joint).
pub const SWEEP_Q_STAR: [f64; MAX_DOF] = GANTRY_Q0;
/// Desired target pose in the camera of the sweep, m.
pub const SWEEP_DEPTH_M: f64 = 0.6;

/// Joint limits of the sweep: a box around q* (the simulation defines the
/// joint space it explores).
pub fn sweep_limits() -> ([f64; MAX_DOF], [f64; MAX_DOF]) {
    let s = SWEEP_Q_STAR;
    (
        [
            s[0] - 0.8,
            s[1] - 0.5,
            s[2] - 0.5,
            s[3] - deg(120.0),
            deg(-75.0),
            deg(-180.0),
            0.0,
        ],
        [
            s[0] + 0.4,
            s[1] + 0.5,
            s[2] + 0.5,
            s[3] + deg(120.0),
            deg(75.0),
            deg(180.0),
            0.0,
        ],
    )
}

/// One initial position of the sweep and its outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepRun {
    pub index: usize,
    pub q0: [f64; MAX_DOF],
    pub converged: bool,
    /// Algorithm 1 was triggered (α > 1): a local minimum was detected.
    pub local_minimum: bool,
    pub limit_hit: bool,
    pub max_weight: f64,
    pub max_alpha: f64,
    pub time_s: f64,
    pub final_error_px: f64,
}

/// Counts of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SweepCounts {
    pub runs: usize,
    pub direct: usize,
    pub local_minima: usize,
    pub escaped: usize,
    pub failed: usize,
    pub limit_hits: usize,
    pub max_weight: f64,
}

impl SweepCounts {
    pub fn of(runs: &[SweepRun]) -> Self {
        let mut c = Self {
            runs: runs.len(),
            ..Self::default()
        };
        for r in runs {
            if r.local_minimum {
                c.local_minima += 1;
                c.escaped += r.converged as usize;
            } else if r.converged {
                c.direct += 1;
            }
            c.failed += !r.converged as usize;
            c.limit_hits += r.limit_hit as usize;
            c.max_weight = c.max_weight.max(r.max_weight);
        }
        c
    }
}

/// The target in the base frame: at `SWEEP_DEPTH_M` in front of the camera at q*.
fn sweep_f_m_o() -> Isometry3<f64> {
    let g = Gantry6::default();
    g.f_m_e(&SWEEP_Q_STAR) * twist::pose([0.0, 0.0, SWEEP_DEPTH_M], [0.0; 3])
}

/// The `count` initial positions of the space-filling design whose 4 points
/// are in front of the camera (at least 0.1 m).
pub fn sweep_initial_positions(count: usize) -> Vec<[f64; MAX_DOF]> {
    let (lo, hi) = sweep_limits();
    let f_m_o = sweep_f_m_o();
    let g = Gantry6::default();
    let half = 0.1;
    let corners = [[-half, -half], [half, -half], [half, half], [-half, half]];
    let mut out = Vec::with_capacity(count);
    let mut i = 1u64;
    while out.len() < count && i < 1_000_000 {
        let h = halton(i, 6);
        i += 1;
        let mut q = [0.0; MAX_DOF];
        for k in 0..6 {
            // Inside the safe interval of the design (5 % margins), so that
            // the plant accepts q0 and the start is not at a limit.
            let a = lo[k] + 0.05 * (hi[k] - lo[k]);
            let b = hi[k] - 0.05 * (hi[k] - lo[k]);
            q[k] = a + h[k] * (b - a);
        }
        let c_m_o = g.f_m_e(&q).inverse() * f_m_o;
        let in_front = corners
            .iter()
            .all(|c| (c_m_o * Point3::new(c[0], c[1], 0.0)).z > 0.1);
        if in_front {
            out.push(q);
        }
    }
    out
}

/// The sweep's `SimConfig` for an initial position.
pub fn sweep_config(q0: &[f64; MAX_DOF]) -> SimConfig {
    let (lo, hi) = sweep_limits();
    let g = Gantry6::default();
    let c_m_o = g.f_m_e(q0).inverse() * sweep_f_m_o();
    let t = c_m_o.translation.vector;
    let tu = twist::thetau(&c_m_o.rotation.to_rotation_matrix());
    let mut plant = with_period(gantry_plant(q0), SWEEP_PERIOD_S);
    // An infinite image plane: a huge sensor with the principal point in the middle.
    plant.camera.intrinsics = sim_plant::config::Intrinsics {
        px: 800.0,
        py: 800.0,
        u0: 5e8,
        v0: 5e8,
        width_px: 1e9,
        height_px: 1e9,
    };
    plant.fixed_camera.enabled = false;
    plant.target.c_t_o_m = [t.x, t.y, t.z];
    plant.target.c_thetau_o_rad = [tu.x, tu.y, tu.z];
    plant.limits.q_min = Some(lo[..6].to_vec()); // 6-joint robots
    plant.limits.q_max = Some(hi[..6].to_vec()); // 6-joint robots
    plant.limits.dq_max = Some(SIM_DQ_MAX[..6].to_vec());
    let task = ibvs_task(Gantry6::e_m_c_default(), SWEEP_DEPTH_M);
    let mut cfg = SimConfig::new("fusion")
        .param("lambda", LAMBDA)
        .choice("strategy", "strict")
        .choice("progress", "off")
        .choice("escape", "on");
    cfg.plant = plant;
    cfg.task = task;
    cfg
}

/// Period of the sweep's plant, s (100 Hz lockstep: the laws do not depend
/// on the period, and it keeps 690 servoings to minutes).
pub const SWEEP_PERIOD_S: f64 = 0.01;
/// Paper: 690 initial positions.
pub const SWEEP_COUNT: usize = 690;
/// Quick form: the first 8 of the design.
pub const SWEEP_QUICK_COUNT: usize = 8;
/// Longest servoing of the sweep, s.
pub const SWEEP_MAX_TIME_S: f64 = 60.0;

fn sweep_one(index: usize, q0: &[f64; MAX_DOF]) -> SweepRun {
    let mut run = SweepRun {
        index,
        q0: *q0,
        converged: false,
        local_minimum: false,
        limit_hit: false,
        max_weight: 0.0,
        max_alpha: 1.0,
        time_s: 0.0,
        final_error_px: f64::NAN,
    };
    let Ok(mut sim) = Sim::new(sweep_config(q0)) else {
        return run;
    };
    let o = sim.run(
        (SWEEP_MAX_TIME_S / SWEEP_PERIOD_S) as u64,
        CONVERGED_PX,
        |_| {},
    );
    run.converged = o.converged;
    run.local_minimum = o.max_alpha > 1.0;
    run.limit_hit = o.limit_hit;
    run.max_weight = o.max_weight;
    run.max_alpha = o.max_alpha;
    run.time_s = sim.plant.time_s();
    run.final_error_px = o.final_error_px;
    run
}

/// Runs the sweep (`SWEEP_COUNT` initial positions, or the quick sample).
pub fn sweep(quick: bool, threads: usize, progress: bool) -> Vec<SweepRun> {
    let count = if quick {
        SWEEP_QUICK_COUNT
    } else {
        SWEEP_COUNT
    };
    let q0s: Vec<(usize, [f64; MAX_DOF])> = sweep_initial_positions(count)
        .into_iter()
        .enumerate()
        .collect();
    parallel_map(&q0s, threads, progress, SWEEP, |(i, q)| sweep_one(*i, q))
}

pub(crate) fn sweep_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = sweep(opts.quick, opts.threads, opts.progress);
    let c = SweepCounts::of(&runs);
    let (lo, hi) = sweep_limits();
    r.setup.push(format!(
        "{} initial joint positions: the Halton sequence over the joint box (5 % inside the limits), kept when the 4 points are ≥ 0.1 m in front of the camera",
        c.runs
    ));
    r.setup.push(format!(
        "gantry limits (m, m, m, °, °, °): min ({}), max ({}); desired q* = (0, 0, 0, −90°, 0, 0), target 0.6 m ahead",
        lo.iter().enumerate().map(|(i, v)| if i < 3 { format!("{v:.2}") } else { format!("{:.0}", v.to_degrees()) }).collect::<Vec<_>>().join(", "),
        hi.iter().enumerate().map(|(i, v)| if i < 3 { format!("{v:.2}") } else { format!("{:.0}", v.to_degrees()) }).collect::<Vec<_>>().join(", ")
    ));
    r.setup.push(format!(
        "infinite image plane (no visibility limit); fusion with strict avoidance (eq. 25–26), escape of Algorithm 1 (α⁺ = 1.05, α⁻ = 0.99), λ = {LAMBDA} 1/s; plant at {:.0} Hz; at most {SWEEP_MAX_TIME_S} s per servoing",
        1.0 / SWEEP_PERIOD_S
    ));
    r.setup.push("direct: converged without Algorithm 1 triggering; local minimum: α rose above 1 (stall detected); escaped: local minimum then converged".into());
    let mut columns = vec!["index".to_string()];
    columns.extend(numbered("q", 6));
    columns.extend(
        [
            "converged",
            "local_minimum",
            "limit_hit",
            "max_weight",
            "max_alpha",
            "time_s",
            "final_error_px",
        ]
        .map(String::from),
    );
    let mut table = Table::new(&columns);
    for run in &runs {
        let mut v = vec![run.index as f64];
        v.extend_from_slice(&run.q0[..6]);
        v.extend_from_slice(&[
            run.converged as u8 as f64,
            run.local_minimum as u8 as f64,
            run.limit_hit as u8 as f64,
            run.max_weight,
            run.max_alpha,
            run.time_s,
            run.final_error_px,
        ]);
        table.push(v);
    }
    r.write_csv(&opts.out_dir, "sweep.csv", &table)?;
    let pct = |k: usize| 100.0 * k as f64 / c.runs.max(1) as f64;
    r.compare(Comparison::new(
        "direct convergences",
        "636 / 690 (92.2 %)",
        format!("{} / {} ({:.1} %)", c.direct, c.runs, pct(c.direct)),
        Verdict::reproduced_or((pct(c.direct) - 100.0 * 636.0 / 690.0).abs() <= 3.0, Verdict::Partly),
        "the paper's joint space and design are not given: this box and its Halton design are ours, and they hold fewer hard starting positions",
    ));
    r.compare(Comparison::new(
        "local minima (all escaped)",
        "54 (54 escaped)",
        format!("{} ({} escaped)", c.local_minima, c.escaped),
        Verdict::reproduced_or(c.local_minima == c.escaped, Verdict::Partly),
        "",
    ));
    r.compare(Comparison::new(
        "failures (no convergence)",
        "0",
        format!("{}", c.failed),
        Verdict::reproduced_if(c.failed == 0),
        "",
    ));
    r.compare(Comparison::new(
        "hard joint limit reached",
        "never (strict avoidance)",
        format!("{} runs", c.limit_hits),
        Verdict::reproduced_if(c.limit_hits == 0),
        "h∞ (eq. 26) grows without bound only in continuous time: at the sweep's 100 Hz step a fast joint can cross the activation band in one step, and the weights saturate at h_max = 100",
    ));
    r.compare(Comparison::new(
        "largest joint weight",
        "< 0.02 (§IV-A's run)",
        fmt(c.max_weight, 4),
        Verdict::reproduced_or(c.max_weight < 0.02, Verdict::Partly),
        "the paper states the bound for the run of §IV-A only; strict avoidance lets weights grow near a limit",
    ));
    let idx: Vec<f64> = runs.iter().map(|x| x.index as f64).collect();
    let p1 = Panel {
        legend: false,
        ..Panel::new("convergence time per initial position", "run", "s").with(Series::new(
            "time",
            idx.clone(),
            runs.iter().map(|x| x.time_s).collect(),
        ))
    };
    let p2 = Panel {
        legend: false,
        ..Panel::new("largest joint weight per run", "run", "h").with(Series::new(
            "h",
            idx,
            runs.iter().map(|x| x.max_weight).collect(),
        ))
    };
    save_into(
        r,
        &opts.out_dir,
        "sweep.png",
        "Sweep: convergence time and largest weight of every run",
        &[p1, p2],
        2,
    )?;
    Ok(())
}

// ---------------------------------------------------------------- viper ---

/// Gain of the Viper runs, 1/s.
pub const VIPER_LAMBDA: f64 = 0.3;
/// Start of the pure rotation: joints 2, 5 and 6 unsafe (ρ = 0.1), joint 6
/// near its lower limit (−6.28 rad).
pub const VIPER_Q0_ROTATION: [f64; MAX_DOF] = [0.0, 0.42, 2.9, 0.0, 1.75, -5.5, 0.0];
/// Start of the complex motion: every joint but 4 unsafe, joint 1 near its
/// upper limit (2.97 rad).
pub const VIPER_Q0_COMPLEX: [f64; MAX_DOF] = [2.85, 0.45, -0.15, 0.0, 1.8, -5.4, 0.0];

/// One Viper run of §V: the target placed from its initial pose c0Mo, the
/// desired pose `depth_m` ahead.
pub fn viper_config(
    q0: [f64; MAX_DOF],
    c_t_o: [f64; 3],
    c_tu_o: [f64; 3],
    depth_m: f64,
) -> SimConfig {
    let mut plant = PlantConfig {
        q0: Some(q0[..6].to_vec()), // the Viper has 6 joints
        ..PlantConfig::default()
    };
    plant.fixed_camera.enabled = false;
    plant.target.c_t_o_m = c_t_o;
    plant.target.c_thetau_o_rad = c_tu_o;
    let task = ibvs_task(kinematics::Viper850::e_m_c_default(), depth_m);
    let mut cfg = SimConfig::new("fusion")
        .param("lambda", VIPER_LAMBDA)
        .choice("strategy", "strict")
        .choice("progress", "on")
        .param("e_0", VIPER_E_0)
        .param("e_1", VIPER_E_1)
        .choice("escape", "on");
    cfg.plant = plant;
    cfg.task = task;
    cfg
}

/// e₀, e₁ of the progress parameter (eq. 27), in ‖e_s‖ units (normalized
/// image coordinates of 4 points: 0.02 ≈ 6 px RMS); not given in the paper.
pub const VIPER_E_0: f64 = 0.02;
pub const VIPER_E_1: f64 = 0.1;

/// Joints (1-based) outside their safe interval (ρ = 0.1) at q.
pub fn unsafe_joints(q: &[f64], q_min: &[f64; MAX_DOF], q_max: &[f64; MAX_DOF]) -> Vec<usize> {
    (0..q.len().min(6))
        .filter(|&i| {
            let z = servo::weights::Zones::new(q_min[i], q_max[i], 0.1, 0.05);
            q[i] < z.safe_lower || q[i] > z.safe_upper
        })
        .map(|i| i + 1)
        .collect()
}

/// The two Viper runs.
#[derive(Debug, Clone)]
pub struct ViperRuns {
    pub rotation: SimRun,
    pub complex: SimRun,
}

pub fn viper(quick: bool) -> anyhow::Result<ViperRuns> {
    let _ = quick;
    let rotation = run_sim(
        "pure rotation",
        viper_config(
            VIPER_Q0_ROTATION,
            [0.0, 0.0, 0.6],
            [0.0, 0.0, deg(150.0)],
            0.6,
        ),
        90.0,
        CONVERGED_PX,
        10,
    )?;
    let complex = run_sim(
        "complex motion",
        viper_config(
            VIPER_Q0_COMPLEX,
            [0.08, -0.06, 0.75],
            [0.3, -0.25, deg(140.0)],
            0.5,
        ),
        90.0,
        CONVERGED_PX,
        10,
    )?;
    Ok(ViperRuns { rotation, complex })
}

fn first_row(run: &SimRun) -> Vec<f64> {
    run.trace.rows.first().cloned().unwrap_or_default()
}

fn last_q(run: &SimRun) -> Vec<f64> {
    (1..=6)
        .map(|i| {
            run.trace
                .column(&format!("q{i}"))
                .last()
                .copied()
                .unwrap_or(f64::NAN)
        })
        .collect()
}

/// Largest weight of joint `i` over the first second of the run.
fn early_weight(run: &SimRun, i: usize) -> f64 {
    let t = run.trace.column("t_s");
    let h = run.weight(i);
    t.iter()
        .zip(&h)
        .filter(|(t, _)| **t <= 1.0)
        .fold(0.0f64, |m, (_, h)| m.max(*h))
}

/// Time after which every joint weight stays zero.
fn weights_off_s(run: &SimRun) -> f64 {
    (0..6)
        .map(|i| run.last_active_s(i))
        .filter(|t| t.is_finite())
        .fold(0.0f64, f64::max)
}

pub(crate) fn viper_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = viper(opts.quick)?;
    r.setup.push("robot: Viper s850 (ViSP's limits), its eye-in-hand camera; 4-point IBVS of a 0.2 m square (desired 0.6 m ahead for the rotation, 0.5 m for the complex motion); plant at 1 kHz".into());
    r.setup.push(format!(
        "fusion: strict avoidance (eq. 25–26), progress parameter on (e₀ = 0.02, e₁ = 0.1), escape on, ρ = 0.1, ρ_a = 0.05, λ = {VIPER_LAMBDA} 1/s"
    ));
    r.setup.push(format!(
        "pure rotation: start q = {:?} rad, target turned by 150° about the optical axis",
        VIPER_Q0_ROTATION
    ));
    r.setup.push(format!(
        "complex motion: start q = {:?} rad, target at (0.08, −0.06, 0.75) m turned by θu = (0.3, −0.25, 2.44) rad",
        VIPER_Q0_COMPLEX
    ));
    write_traces(r, &opts.out_dir, &[&runs.rotation, &runs.complex])?;
    for (run, q0, paper_unsafe, paper_weight, paper_desired) in [
        (
            &runs.rotation,
            VIPER_Q0_ROTATION,
            "2, 5, 6",
            "joint 6: 0.8, then quickly decreasing",
            "2, 3",
        ),
        (
            &runs.complex,
            VIPER_Q0_COMPLEX,
            "all but 4",
            "joint 1: 3.7",
            "—",
        ),
    ] {
        let start = unsafe_joints(&q0, &run.q_min, &run.q_max);
        let end = unsafe_joints(&last_q(run), &run.q_min, &run.q_max);
        r.compare(Comparison::new(
            format!("{}: unsafe joints at the start", run.name),
            paper_unsafe,
            format!("{start:?}"),
            Verdict::Partly,
            "start positions chosen to match the paper's description; the paper's exact joint values are not given",
        ));
        let (wi, wv) = (0..6)
            .map(|i| (i, early_weight(run, i)))
            .fold((0, 0.0), |b, x| if x.1 > b.1 { x } else { b });
        r.compare(Comparison::new(
            format!("{}: largest initial weight", run.name),
            paper_weight,
            format!("joint {}: {:.2}", wi + 1, wv),
            Verdict::Partly,
            "weights depend on the units of the task (normalized coordinates here) and on the start",
        ));
        r.compare(Comparison::new(
            format!("{}: converged without reaching a limit", run.name),
            "yes",
            format!(
                "{} in {:.1} s, limit {}, every weight 0 after {:.1} s",
                converged_text(run.converged),
                run.time_s,
                if run.limit_hit {
                    "reached"
                } else {
                    "not reached"
                },
                weights_off_s(run)
            ),
            Verdict::reproduced_if(run.converged && !run.limit_hit),
            "",
        ));
        r.compare(Comparison::new(
            format!(
                "{}: desired position unsafe for joints (progress parameter needed)",
                run.name
            ),
            paper_desired,
            format!("{end:?}"),
            if end.is_empty() {
                Verdict::NotReproduced
            } else {
                Verdict::Partly
            },
            "",
        ));
    }
    let e = &runs.complex.trace;
    let err = e.column("error_px");
    let first = err.first().copied().unwrap_or(f64::NAN);
    let peak = err.iter().copied().fold(f64::NAN, f64::max);
    r.compare(Comparison::new(
        "complex motion: the visual error increases first",
        "yes (first 100 iterations)",
        format!("start {first:.0} px, peak {peak:.0} px"),
        Verdict::reproduced_if(peak > first + 1.0),
        "",
    ));
    let _ = first_row;
    for (run, file) in [
        (&runs.rotation, "viper_rotation.png"),
        (&runs.complex, "viper_complex.png"),
    ] {
        let t = run.trace.column("t_s");
        let mut a =
            Panel::new("(a) joints, normalized to their limits", "t (s)", "").y_range(-1.05, 1.05);
        for v in [-0.9, -0.8, 0.8, 0.9] {
            a = a.hline(v);
        }
        let b = Panel::new("(b) visual error", "t (s)", "px")
            .with(Series::over_time("RMS", &run.trace, "error_px"));
        let mut c = Panel::new("(c) image points", "u (px)", "v (px)")
            .x_range(0.0, 640.0)
            .y_range(0.0, 480.0);
        let mut d = Panel::new("(d) joint weights", "t (s)", "h");
        for i in 0..6 {
            a = a.with(Series::new(
                format!("q{}", i + 1),
                t.clone(),
                run.normalized_joint(i),
            ));
            let h = format!("h{}", i + 1);
            d = d.with(Series::over_time(h.as_str(), &run.trace, &h));
        }
        for k in 1..=4 {
            c = c.with(Series::new(
                format!("P{k}"),
                run.trace.column(&format!("u{k}")),
                run.trace.column(&format!("v{k}")),
            ));
        }
        save_into(r, &opts.out_dir, file, &format!("{}: (a) joints (±0.8 safe, ±0.9 activation), (b) error, (c) image trajectories, (d) weights", run.name), &[a, b, c, d], 2)?;
    }
    let _ = max_abs;
    Ok(())
}
