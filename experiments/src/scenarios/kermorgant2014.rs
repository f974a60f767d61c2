//! Kermorgant & Chaumette 2014: constraints as weighted features
//! (`weighted`, eq. 17): q̇ = −λ (HJ)⁺ H e.
//!
//! - `wall` (§III-C4, Fig. 5; §IV-C, Fig. 9): the 2-D Cartesian robot
//!   (`kinematics::Cartesian2d` in the plant), task x → x* (J = I₂), walls as
//!   distance features d with d* = middle of [0, 2d*]. The daemon's task
//!   builder has no position task nor walls, so the scenario builds the
//!   law's `TickInput` (task rows and one constraint row per wall) itself.
//!   Runs: minimal weight to x1 = (−2, 0) (h_min = 1, initial h = 0.5), the
//!   generic weight to x1, self-avoidance to x2 = (2, 0) (h_min = 0); a
//!   corridor with a constant gain and with the adaptive gain (eq. 50).
//! - `sweep` (§V-F): PBVS of a 12-node object with the visibility of its
//!   nodes in the eye-in-hand camera, the 30 landmark dots in the eye-to-hand
//!   camera and the 6 joints — 96 features — over pairs of 100 initial and
//!   100 final poses (9 900 servoings), on `Sim`.

use super::rig::Rig;
use super::sweep::{halton, parallel_map};
use super::trace::{max_abs, sign_changes};
use super::{deg, gantry_plant, with_period, RunOptions};
use crate::figures::{save_into, Panel, Series};
use crate::report::{fmt, Comparison, Report, Table, Verdict};
use crate::sim::{Sim, SimConfig};
use faer::Mat;
use kinematics::{twist, Cartesian2d, Gantry6, Robot, MAX_DOF};
use servo::task::{TaskConfig, TaskKind};
use servo::weighted::WeightedLaw;
use servo::{ConstraintKind, Constraints, ControlLaw, Dims, RobotState, Task, TickInput};
use sim_plant::{PlantConfig, TargetLayout};

pub const WALL: &str = "kermorgant2014-wall";
pub const SWEEP: &str = "kermorgant2014-sweep";

// ----------------------------------------------------------------- wall ---

/// A wall: the segment from `a` to `b` (m); the constraint is the distance
/// d to the segment, kept in [0, 2 d*] with d* its reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    pub a: [f64; 2],
    pub b: [f64; 2],
    /// Reference distance d* (the middle of [0, 2 d*]), m.
    pub d_star: f64,
}

impl Wall {
    /// Distance from `p` to the segment and its gradient ∂d/∂p.
    pub fn distance(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        let ab = [self.b[0] - self.a[0], self.b[1] - self.a[1]];
        let ap = [p[0] - self.a[0], p[1] - self.a[1]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1];
        let s = ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0);
        let c = [self.a[0] + s * ab[0], self.a[1] + s * ab[1]];
        let v = [p[0] - c[0], p[1] - c[1]];
        let d = v[0].hypot(v[1]);
        if d < 1e-12 {
            return (0.0, [0.0, 0.0]);
        }
        (d, [v[0] / d, v[1] / d])
    }
}

/// One 2-D run's set-up.
#[derive(Debug, Clone, PartialEq)]
pub struct WallSetup {
    pub name: String,
    pub start: [f64; 2],
    pub goal: [f64; 2],
    pub walls: Vec<Wall>,
    /// ρ and ρ_a of the distance features (fractions of [0, 2 d*]).
    pub rho: f64,
    pub rho_a: f64,
    /// Minimal weighting (eq. 42–43) or generic (eq. 12).
    pub minimal: bool,
    /// Adaptive gain (eq. 50) or constant λ.
    pub adaptive: bool,
    pub lambda: f64,
    /// Integration period, s (the iteration of the paper's simulation).
    pub period_s: f64,
    pub max_time_s: f64,
    /// Algorithm 1 (local-minimum escape) with this stall threshold v_ε,
    /// m/s; `None`: off.
    pub escape_v_epsilon: Option<f64>,
    /// Stop once converged (error < 1 mm for 5 ticks); `false` runs on to
    /// `max_time_s`.
    pub stop_when_converged: bool,
}

/// What a 2-D run measured.
#[derive(Debug, Clone)]
pub struct WallRun {
    pub setup: WallSetup,
    pub converged: bool,
    pub time_s: f64,
    /// h_min and h of the first wall at the first tick.
    pub h_min_start: f64,
    pub h_start: f64,
    /// Smallest distance to each wall over the run, m.
    pub min_distance: Vec<f64>,
    pub max_weight: f64,
    /// Sign changes of ẋ (x velocity) while a weight is non-zero.
    pub oscillations: usize,
    /// Final weights.
    pub h_end: Vec<f64>,
    pub final_error_m: f64,
    pub trace: Table,
    /// α of Algorithm 1 at each row of `trace` (1 with the escape off).
    pub alpha: Vec<f64>,
}

/// Runs one 2-D servoing with the `weighted` law.
pub fn wall_run(setup: &WallSetup) -> anyhow::Result<WallRun> {
    let cartesian = PlantConfig {
        robot: "cartesian2d".into(),
        q0: Some(setup.start.to_vec()),
        ..PlantConfig::default()
    };
    let mut plant = with_period(cartesian, setup.period_s);
    // The law's velocity, not the plant's saturation, shapes the path.
    plant.limits.dq_max = Some(vec![100.0, 100.0]);
    plant.fixed_camera.enabled = false;
    let mut rig = Rig::new(plant)?;
    let p = setup.walls.len();
    let mut law = WeightedLaw::new(Dims {
        max_task: 2,
        max_constraints: p.max(1),
        dof: 2,
    });
    {
        let t = law.params_mut();
        let err = |e| anyhow::anyhow!("weighted: {e:?}");
        t.set("lambda", setup.lambda).map_err(err)?;
        t.set_choice(
            "gain",
            if setup.adaptive {
                "adaptive"
            } else {
                "constant"
            },
        )
        .map_err(err)?;
        t.set("rho_joint", setup.rho).map_err(err)?;
        t.set("rho_a_joint", setup.rho_a).map_err(err)?;
        t.set_choice(
            "weighting_joint",
            if setup.minimal { "minimal" } else { "generic" },
        )
        .map_err(err)?;
        t.set_choice("progress", "off").map_err(err)?;
        if let Some(v_epsilon) = setup.escape_v_epsilon {
            t.set_choice("escape", "on").map_err(err)?;
            t.set("v_epsilon", v_epsilon).map_err(err)?;
        } else {
            t.set_choice("escape", "off").map_err(err)?;
        }
    }
    let robot = Cartesian2d::default();
    let mut j = Mat::<f64>::zeros(2, 2);
    j[(0, 0)] = 1.0;
    j[(1, 1)] = 1.0;
    let mut e_j_e = Mat::<f64>::zeros(6, 2);
    let m6 = robot.e_j_e(&[0.0; MAX_DOF]);
    for r in 0..6 {
        for c in 0..2 {
            e_j_e[(r, c)] = m6[(r, c)];
        }
    }
    let mut c_j = Mat::<f64>::zeros(p.max(1), 2);
    let mut s = vec![0.0; p];
    let lower = vec![0.0; p];
    let upper: Vec<f64> = setup.walls.iter().map(|w| 2.0 * w.d_star).collect();
    let kinds = vec![ConstraintKind::Joint; p];
    let mut cols = vec!["t_s", "x", "y", "dx", "dy", "error_m", "lambda"]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
    for k in 1..=p {
        cols.push(format!("d{k}"));
        cols.push(format!("h{k}"));
        cols.push(format!("h_min{k}"));
        cols.push(format!("mu{k}"));
    }
    let mut trace = Table::new(&cols);
    let mut run = WallRun {
        setup: setup.clone(),
        converged: false,
        time_s: 0.0,
        h_min_start: f64::NAN,
        h_start: f64::NAN,
        min_distance: vec![f64::INFINITY; p],
        max_weight: 0.0,
        oscillations: 0,
        h_end: vec![0.0; p],
        final_error_m: f64::NAN,
        trace: Table::default(),
        alpha: Vec::new(),
    };
    let mut dq = [0.0; 2];
    let mut dx_active = Vec::new();
    let ticks = (setup.max_time_s / setup.period_s).round() as u64;
    let mut settled = 0;
    for tick in 0..ticks {
        let (joint, _) = rig.observe();
        let q = [joint.q[0], joint.q[1]];
        let e = [q[0] - setup.goal[0], q[1] - setup.goal[1]];
        for (k, w) in setup.walls.iter().enumerate() {
            // A wall is one-sided: past d* the feature stays at its reference
            // (s = d*, ∂s/∂q = 0), so only the lower bound ever weighs.
            let (d, g) = w.distance(q);
            let far = d >= w.d_star;
            s[k] = d.min(w.d_star);
            c_j[(k, 0)] = if far { 0.0 } else { g[0] };
            c_j[(k, 1)] = if far { 0.0 } else { g[1] };
            run.min_distance[k] = run.min_distance[k].min(d);
        }
        let input = TickInput {
            time_s: rig.time_s(),
            dt_s: setup.period_s,
            task: Task {
                e: &e,
                j: j.as_ref(),
                j_desired: j.as_ref(),
                px_per_unit: f64::NAN,
            },
            robot: RobotState {
                q: &q,
                q_min: &joint.q_min[..2],
                q_max: &joint.q_max[..2],
                e_j_e: e_j_e.as_ref(),
            },
            constraints: Constraints {
                s: &s,
                lower: &lower,
                upper: &upper,
                kind: &kinds,
                j: c_j.as_ref().submatrix(0, 0, p, 2),
            },
            occluder: None,
        };
        let report = law
            .compute(&input, &mut dq)
            .map_err(|e| anyhow::anyhow!("weighted: {e}"))?;
        let h = law.weights().to_vec();
        let terms = law.constraint_terms().to_vec();
        if tick == 0 && p > 0 {
            run.h_min_start = terms[0].h_min;
            run.h_start = h[0];
        }
        let hmax = h.iter().fold(0.0f64, |a, b| a.max(*b));
        run.max_weight = run.max_weight.max(hmax);
        if hmax > 0.0 {
            dx_active.push(dq[0]);
        }
        let err = e[0].hypot(e[1]);
        let mut row = vec![rig.time_s(), q[0], q[1], dq[0], dq[1], err, report.lambda];
        for k in 0..p {
            row.extend_from_slice(&[s[k], h[k], terms[k].h_min, terms[k].mu]);
        }
        trace.push(row);
        run.alpha.push(report.alpha);
        run.h_end = h;
        run.final_error_m = err;
        settled = if err < 1e-3 { settled + 1 } else { 0 };
        run.converged |= settled >= 5;
        if run.converged && setup.stop_when_converged {
            break;
        }
        rig.apply(&dq);
    }
    run.time_s = rig.time_s();
    run.oscillations = sign_changes(&dx_active, 1e-3);
    run.trace = trace;
    Ok(run)
}

/// The wall of Fig. 5: x = −2 m for y ∈ [3.5, 10] m, d* = 4 m, d^s = 3 m,
/// d^a = 1 m (it ends 3.5 m above x1, so x1 itself is safe).
pub fn fig5_wall() -> Wall {
    Wall {
        a: [-2.0, 3.5],
        b: [-2.0, 10.0],
        d_star: 4.0,
    }
}

fn wall_setup(name: &str, goal: [f64; 2], minimal: bool) -> WallSetup {
    WallSetup {
        name: name.into(),
        start: [0.0, 4.0],
        goal,
        walls: vec![fig5_wall()],
        // d^s = 3 = ρ · 8, d^a = 1 = ρ_a · 8.
        rho: 3.0 / 8.0,
        rho_a: 1.0 / 8.0,
        minimal,
        adaptive: false,
        lambda: 1.0,
        period_s: 0.01,
        max_time_s: 30.0,
        escape_v_epsilon: None,
        stop_when_converged: true,
    }
}

/// The corridor of Fig. 9: walls x = ±0.5 m for y ∈ [2, 8] m, d* = 0.5 m
/// (centre line), d^s = 0.3 m, d^a = 0.1 m; from (0, 0) to (1.5, 10) m.
fn corridor_setup(name: &str, adaptive: bool) -> WallSetup {
    WallSetup {
        name: name.into(),
        start: [0.0, 0.0],
        goal: [1.5, 10.0],
        walls: vec![
            Wall {
                a: [-0.5, 2.0],
                b: [-0.5, 8.0],
                d_star: 0.5,
            },
            Wall {
                a: [0.5, 2.0],
                b: [0.5, 8.0],
                d_star: 0.5,
            },
        ],
        rho: 0.2 / 1.0,
        rho_a: 0.1 / 1.0,
        minimal: false,
        adaptive,
        lambda: CORRIDOR_LAMBDA,
        period_s: CORRIDOR_PERIOD_S,
        max_time_s: 120.0,
        escape_v_epsilon: None,
        stop_when_converged: true,
    }
}

/// Gain of the corridor runs (λ₀ of eq. 50 when adaptive), 1/s.
pub const CORRIDOR_LAMBDA: f64 = 1.0;
/// Period of the corridor runs: one iteration of the paper's simulation, s.
pub const CORRIDOR_PERIOD_S: f64 = 0.1;

/// Every run of the 2-D scenario.
#[derive(Debug, Clone)]
pub struct WallRuns {
    pub minimal_x1: WallRun,
    pub generic_x1: WallRun,
    pub minimal_x2: WallRun,
    pub corridor_constant: WallRun,
    pub corridor_adaptive: WallRun,
}

pub fn wall(quick: bool) -> anyhow::Result<WallRuns> {
    let _ = quick;
    Ok(WallRuns {
        minimal_x1: wall_run(&wall_setup("minimal weight to x1", [-2.0, 0.0], true))?,
        generic_x1: wall_run(&wall_setup("generic weight to x1", [-2.0, 0.0], false))?,
        minimal_x2: wall_run(&wall_setup("minimal weight to x2", [2.0, 0.0], true))?,
        corridor_constant: wall_run(&corridor_setup("corridor, constant gain", false))?,
        corridor_adaptive: wall_run(&corridor_setup("corridor, adaptive gain", true))?,
    })
}

pub(crate) fn wall_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = wall(opts.quick)?;
    r.setup.push("robot: the 2-D Cartesian robot (kinematics::Cartesian2d) in the plant; task e = x − x*, J = I₂ (eq. 45); the scenario builds the TickInput (the task builder has no position task)".into());
    r.setup.push("wall (Fig. 5): the segment x = −2 m, y ∈ [3.5, 10] m; constraint = distance d to the segment, one-sided (s = min(d, d*)), in [0, 8] m (d* = 4 m the middle), ρ = 3/8, ρ_a = 1/8 so d^s = 3 m, d^a = 1 m; start x0 = (0, 4) m (d = 2 m); λ = 1 1/s constant, 100 Hz".into());
    r.setup.push(format!(
        "corridor (Fig. 9): walls x = ±0.5 m for y ∈ [2, 8] m, each distance in [0, 1] m (d* = 0.5 m), ρ = 0.2, ρ_a = 0.1, generic weights (eq. 12), from (0, 0) to (1.5, 10) m; λ = {CORRIDOR_LAMBDA} 1/s constant vs adaptive (λ₀ = 1, λ∞ = 0.1, λ₀′ = 0.5, eq. 50), one iteration = {CORRIDOR_PERIOD_S} s"
    ));
    for run in [
        &runs.minimal_x1,
        &runs.generic_x1,
        &runs.minimal_x2,
        &runs.corridor_constant,
        &runs.corridor_adaptive,
    ] {
        let file = format!(
            "{}.csv",
            run.setup.name.replace([' ', ','], "_").replace("__", "_")
        );
        r.write_csv(&opts.out_dir, &file, &run.trace)?;
    }
    let m1 = &runs.minimal_x1;
    r.compare(Comparison::new(
        "x1 = (−2, 0): minimal weight h_min at the start (eq. 42)",
        "1",
        fmt(m1.h_min_start, 4),
        Verdict::reproduced_if((m1.h_min_start - 1.0).abs() < 1e-6),
        "",
    ));
    r.compare(Comparison::new(
        "x1: weight at the start, h = μ(d) h_min (d = 2 m)",
        "0.5",
        fmt(m1.h_start, 4),
        Verdict::reproduced_if((m1.h_start - 0.5).abs() < 1e-6),
        "",
    ));
    let hmax1 = max_abs(&m1.trace.column("h1"));
    r.compare(Comparison::new(
        "x1: weight then increases as the robot approaches the wall, null once passed",
        "increases from 0.5, then 0",
        format!(
            "max {:.3}, final {:.3}; closest approach d = {:.3} m (d^a = 1 m)",
            hmax1, m1.h_end[0], m1.min_distance[0]
        ),
        Verdict::reproduced_if(hmax1 > 0.5 && m1.h_end[0] == 0.0 && m1.converged),
        "",
    ));
    let m2 = &runs.minimal_x2;
    r.compare(Comparison::new(
        "x2 = (2, 0): self-avoidance, h_min = 0",
        "c = 2 > 0 → h_min = 0, straight line",
        format!(
            "h_min = {}, largest weight {:.3}",
            fmt(m2.h_min_start, 4),
            m2.max_weight
        ),
        Verdict::reproduced_if(m2.h_min_start == 0.0 && m2.max_weight == 0.0),
        "",
    ));
    let g1 = &runs.generic_x1;
    r.compare(Comparison::new(
        "x1 with the generic weight (eq. 12): larger detour than the minimal weight",
        "dotted trajectory of Fig. 5a keeps further from the wall",
        format!(
            "closest approach {:.3} m (generic) vs {:.3} m (minimal)",
            g1.min_distance[0], m1.min_distance[0]
        ),
        Verdict::reproduced_if(g1.min_distance[0] > m1.min_distance[0]),
        "",
    ));
    let (cc, ca) = (&runs.corridor_constant, &runs.corridor_adaptive);
    r.compare(Comparison::new(
        "corridor: oscillations (sign changes of ẋ while a weight is active)",
        "constant gain oscillates between the walls, adaptive gain is smooth",
        format!(
            "constant {} (largest weight {:.1}), adaptive {} (largest weight {:.1})",
            cc.oscillations, cc.max_weight, ca.oscillations, ca.max_weight
        ),
        Verdict::reproduced_if(cc.oscillations > ca.oscillations),
        "oscillations come from the discretisation: they need a coarse iteration (0.1 s here); the paper does not give its step",
    ));
    let walls_ok = |w: &WallRun| w.min_distance.iter().all(|d| *d > 0.0);
    r.compare(Comparison::new(
        "corridor: walls never crossed",
        "yes",
        format!("constant: {}, adaptive: {}", walls_ok(cc), walls_ok(ca)),
        Verdict::reproduced_if(walls_ok(cc) && walls_ok(ca)),
        "",
    ));
    wall_figures(r, &opts.out_dir, &runs)?;
    Ok(())
}

fn wall_figures(r: &mut Report, dir: &std::path::Path, runs: &WallRuns) -> anyhow::Result<()> {
    let traj = |run: &WallRun, c: usize, dashed: bool| {
        let s = Series::new(
            run.setup.name.as_str(),
            run.trace.column("x"),
            run.trace.column("y"),
        )
        .color(c);
        if dashed {
            s.dashed()
        } else {
            s
        }
    };
    let mut a = Panel::new("(a) trajectories", "x (m)", "y (m)")
        .with(traj(&runs.minimal_x1, 0, false))
        .with(traj(&runs.generic_x1, 1, true))
        .with(traj(&runs.minimal_x2, 2, false))
        .x_range(-3.0, 3.0)
        .y_range(-0.5, 5.0);
    a.vlines.push((-2.0, 3.5, 10.0));
    let b = Panel::new("(b) weight to x1", "t (s)", "h")
        .with(Series::over_time("minimal h", &runs.minimal_x1.trace, "h1"))
        .with(Series::over_time("h_min", &runs.minimal_x1.trace, "h_min1").dashed())
        .with(
            Series::over_time("generic h", &runs.generic_x1.trace, "h1")
                .color(1)
                .dashed(),
        );
    save_into(r, dir, "wall.png", "Fig. 5: (a) trajectories to x1 with the minimal weight (—) and the generic weight (- -), to x2 (self-avoidance), the wall in black; (b) weights", &[a, b], 2)?;
    let mut c = Panel::new("(a) corridor trajectories", "x (m)", "y (m)")
        .with(traj(&runs.corridor_constant, 2, false))
        .with(traj(&runs.corridor_adaptive, 1, true))
        .x_range(-1.0, 2.0)
        .y_range(-0.5, 10.5);
    c.vlines.push((-0.5, 2.0, 8.0));
    c.vlines.push((0.5, 2.0, 8.0));
    let d = Panel::new("(b) gain λ", "t (s)", "1/s")
        .with(Series::over_time("constant", &runs.corridor_constant.trace, "lambda").color(2))
        .with(Series::over_time("adaptive", &runs.corridor_adaptive.trace, "lambda").color(1));
    save_into(
        r,
        dir,
        "corridor.png",
        "Fig. 9: corridor with a constant gain (—) and the adaptive gain (- -); walls in black",
        &[c, d],
        2,
    )
}

// ---------------------------------------------------------------- sweep ---

/// Which constraints a sweep variant adds to the PBVS task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// Case 0: pure PBVS (`classic`), no constraint.
    Pbvs,
    /// Case 1: PBVS + eye-in-hand visibility of the 12 nodes (`weighted`).
    Visibility,
    /// Case 3: PBVS + both visibilities + joints: 96 features (`weighted`).
    All,
}

impl Variant {
    pub fn name(self) -> &'static str {
        match self {
            Self::Pbvs => "pbvs",
            Self::Visibility => "pbvs+eye-in-hand",
            Self::All => "96 features",
        }
    }
}

/// Poses of the object in the camera (translation m, θu rad): the first
/// `count` points of a Halton design (t within ±0.1 m laterally, 0.5–0.7 m
/// ahead, θu within ±20°, ±20°, ±90°) whose 12 nodes all lie inside the
/// safe region of the eye-in-hand image (5 % from the borders).
pub fn sweep_poses(count: usize) -> Vec<([f64; 3], [f64; 3])> {
    let cam = kinematics::Camera::viper_default();
    let nodes = sim_plant::scene::target_points(&sweep_target());
    let mut out = Vec::with_capacity(count);
    let mut i = 1u64;
    while out.len() < count && i < 100_000 {
        let h = halton(i, 6);
        i += 1;
        let c = |k: usize, half: f64| (2.0 * h[k] - 1.0) * half;
        let pose = (
            [c(0, 0.1), c(1, 0.1), 0.6 + c(2, 0.1)],
            [c(3, deg(20.0)), c(4, deg(20.0)), c(5, deg(90.0))],
        );
        let c_m_o = twist::pose(pose.0, pose.1);
        let inside = nodes.iter().all(|p| {
            let q = cam.project_from(&c_m_o, &kinematics::nalgebra::Point3::new(p[0], p[1], p[2]));
            q.z > 0.0
                && q.u > 0.05 * cam.width
                && q.u < 0.95 * cam.width
                && q.v > 0.05 * cam.height
                && q.v < 0.95 * cam.height
        });
        if inside {
            out.push(pose);
        }
    }
    out
}

/// The observed object: 12 nodes on a 0.2 m wide 3 × 4 grid.
pub fn sweep_target() -> sim_plant::config::TargetConfig {
    sim_plant::config::TargetConfig {
        layout: TargetLayout::Grid,
        rows: 3,
        cols: 4,
        size_m: 0.2,
        ..sim_plant::config::TargetConfig::default()
    }
}

/// Gantry start of the sweep; optical axis along +x of the base.
pub const SWEEP_Q0: [f64; MAX_DOF] = [0.0, 0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0];
/// Plant period of the sweep, s.
pub const SWEEP_PERIOD_S: f64 = 0.01;
pub const SWEEP_MAX_TIME_S: f64 = 30.0;
/// Paper: 100 initial × 99 final poses.
pub const SWEEP_POSES: usize = 100;
/// Quick form: 4 initial × 3 final.
pub const SWEEP_QUICK_POSES: usize = 4;

/// The `SimConfig` of one servoing of the sweep.
pub fn sweep_config(
    variant: Variant,
    start: ([f64; 3], [f64; 3]),
    goal: ([f64; 3], [f64; 3]),
) -> SimConfig {
    let mut plant = with_period(gantry_plant(&SWEEP_Q0), SWEEP_PERIOD_S);
    // Table 1's translations and q4; q5 ∈ ±60° (q0 has q5 = 0, 5° from Table
    // 1's −5°), q6 ∈ ±180° (pose pairs differ by up to 180° about z).
    let mut q_min = Gantry6::default().q_min;
    let mut q_max = Gantry6::default().q_max;
    q_min[4] = deg(-60.0);
    q_max[4] = deg(60.0);
    q_min[5] = deg(-180.0);
    q_max[5] = deg(180.0);
    plant.limits.q_min = Some(q_min[..6].to_vec()); // 6-joint robots
    plant.limits.q_max = Some(q_max[..6].to_vec()); // 6-joint robots
    plant.target = sweep_target();
    plant.target.c_t_o_m = start.0;
    plant.target.c_thetau_o_rad = start.1;
    // The eye-to-hand camera, 1.5 m to the side, the flange 0.1 m above its
    // optical axis (in the upper half of its image, as in Fig. 12b).
    plant.fixed_camera.enabled = true;
    plant.fixed_camera.position_m = [0.3, -1.5, 0.0];
    plant.fixed_camera.look_at_m = [0.3, 0.0, -0.1];
    let task = TaskConfig {
        kind: TaskKind::Pbvs,
        e_m_c: Gantry6::e_m_c_default(),
        cd_m_o: twist::pose(goal.0, goal.1),
        min_visible_points: 0,
        visibility_constraints: variant != Variant::Pbvs,
        eye_to_hand_constraints: variant == Variant::All,
    };
    let mut cfg = match variant {
        Variant::Pbvs => SimConfig::new("classic").param("lambda", 1.0),
        Variant::Visibility => SimConfig::new("weighted")
            .param("lambda", 1.0)
            .param("rho_joint", 0.0)
            .param("rho_a_joint", 0.0)
            .choice("progress", "joints"),
        Variant::All => SimConfig::new("weighted")
            .param("lambda", 1.0)
            .choice("progress", "joints"),
    };
    cfg.plant = plant;
    cfg.task = task;
    cfg
}

/// One servoing of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepRun {
    pub variant: Variant,
    pub start: usize,
    pub goal: usize,
    pub converged: bool,
    /// Every node stayed in the eye-in-hand image the whole run.
    pub visible: bool,
    /// Every landmark dot stayed in the eye-to-hand image.
    pub markers_visible: bool,
    pub limit_hit: bool,
    pub max_weight: f64,
    pub time_s: f64,
}

impl SweepRun {
    /// Converged while keeping every constraint of the paper's case.
    pub fn success(&self) -> bool {
        self.converged && self.visible
    }
}

fn sweep_one(variant: Variant, poses: &[([f64; 3], [f64; 3])], i: usize, j: usize) -> SweepRun {
    let mut run = SweepRun {
        variant,
        start: i,
        goal: j,
        converged: false,
        visible: true,
        markers_visible: true,
        limit_hit: false,
        max_weight: 0.0,
        time_s: 0.0,
    };
    let Ok(mut sim) = Sim::new(sweep_config(variant, poses[i], poses[j])) else {
        run.visible = false;
        return run;
    };
    let ticks = (SWEEP_MAX_TIME_S / SWEEP_PERIOD_S) as u64;
    let mut below = 0;
    for _ in 0..ticks {
        let row = sim.step();
        run.visible &= row.visible_points == row.n_points;
        let s = sim.plant.sensor_sample();
        run.markers_visible &= s.markers().iter().all(|m| m.visible == 1);
        run.limit_hit |= row.limit_hit;
        run.max_weight = run.max_weight.max(row.max_weight);
        below = if row.fault == 0 && row.error_px < 0.5 {
            below + 1
        } else {
            0
        };
        if below >= 20 {
            run.converged = true;
            break;
        }
    }
    run.time_s = sim.plant.time_s();
    run
}

/// Success rates of one variant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VariantCounts {
    pub runs: usize,
    pub converged: usize,
    /// Converged with every node kept in the eye-in-hand image.
    pub success: usize,
    pub markers_kept: usize,
    pub limit_hits: usize,
    pub max_weight: f64,
}

impl VariantCounts {
    pub fn of(runs: &[SweepRun], v: Variant) -> Self {
        let mut c = Self::default();
        for r in runs.iter().filter(|r| r.variant == v) {
            c.runs += 1;
            c.converged += r.converged as usize;
            c.success += r.success() as usize;
            c.markers_kept += (r.success() && r.markers_visible) as usize;
            c.limit_hits += r.limit_hit as usize;
            c.max_weight = c.max_weight.max(r.max_weight);
        }
        c
    }

    pub fn rate(&self) -> f64 {
        self.success as f64 / self.runs.max(1) as f64
    }
}

/// Every servoing of the sweep for the three variants.
pub fn sweep(quick: bool, threads: usize, progress: bool) -> Vec<SweepRun> {
    let n = if quick {
        SWEEP_QUICK_POSES
    } else {
        SWEEP_POSES
    };
    let poses = sweep_poses(n);
    let mut items = Vec::new();
    for v in [Variant::Pbvs, Variant::Visibility, Variant::All] {
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    items.push((v, i, j));
                }
            }
        }
    }
    parallel_map(&items, threads, progress, SWEEP, |&(v, i, j)| {
        sweep_one(v, &poses, i, j)
    })
}

pub(crate) fn sweep_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = sweep(opts.quick, opts.threads, opts.progress);
    let n = if opts.quick {
        SWEEP_QUICK_POSES
    } else {
        SWEEP_POSES
    };
    r.setup.push(format!(
        "{n} object poses (Halton design: t within ±0.1 m laterally, 0.5–0.7 m ahead, θu within ±20°, ±20°, ±90°, kept when all 12 nodes are 5 % inside the image); every ordered pair (start ≠ goal): {} servoings per variant",
        n * (n - 1)
    ));
    r.setup.push("robot: the gantry (Table 1 limits but q5 ∈ ±60°, q6 ∈ ±180°, progress parameter on the joints as §V-D); eye-in-hand camera 640 × 480, object = 12 nodes on a 0.2 m wide 3 × 4 grid; eye-to-hand camera 1.5 m away watching the 30 landmark dots".into());
    r.setup.push("variants: PBVS alone (classic, λ = 1), PBVS + eye-in-hand visibility (weighted, case 1: 6 + 24 features, generic weights, ρ = 5 %), all constraints (weighted, case 3: 6 + 24 + 60 + 6 = 96 features, joints ρ = 10 %, ρ_a = 5 %); adaptive gain λ₀ = 1, λ∞ = 0.1, λ₀′ = 0.5".into());
    r.setup.push(format!(
        "success = converged (RMS node error < 0.5 px) within {SWEEP_MAX_TIME_S} s with every node in the eye-in-hand image the whole run; plant at {:.0} Hz",
        1.0 / SWEEP_PERIOD_S
    ));
    let mut table = Table::new(&[
        "variant",
        "start",
        "goal",
        "converged",
        "visible",
        "markers_visible",
        "limit_hit",
        "max_weight",
        "time_s",
    ]);
    for x in &runs {
        table.push(vec![
            x.variant as u8 as f64,
            x.start as f64,
            x.goal as f64,
            x.converged as u8 as f64,
            x.visible as u8 as f64,
            x.markers_visible as u8 as f64,
            x.limit_hit as u8 as f64,
            x.max_weight,
            x.time_s,
        ]);
    }
    r.write_csv(&opts.out_dir, "sweep.csv", &table)?;
    let pb = VariantCounts::of(&runs, Variant::Pbvs);
    let vis = VariantCounts::of(&runs, Variant::Visibility);
    let all = VariantCounts::of(&runs, Variant::All);
    r.compare(Comparison::new(
        "servoings",
        "9 900",
        format!("{} per variant", vis.runs),
        Verdict::reproduced_or(vis.runs == 9900, Verdict::Partly),
        if opts.quick { "quick sample" } else { "" },
    ));
    r.compare(Comparison::new(
        "converge keeping the visibility (PBVS + eye-in-hand visibility)",
        "98 %",
        format!(
            "{:.1} % ({} / {})",
            100.0 * vis.rate(),
            vis.success,
            vis.runs
        ),
        Verdict::reproduced_or(vis.rate() >= 0.98, Verdict::Partly),
        "our pose set is not the paper's",
    ));
    r.compare(Comparison::new(
        "largest weight (PBVS + eye-in-hand visibility)",
        "< 20",
        fmt(vis.max_weight, 2),
        Verdict::reproduced_or(vis.max_weight < 20.0, Verdict::Partly),
        "",
    ));
    r.compare(Comparison::new(
        "converge keeping the visibility, PBVS alone",
        "— (case 0 loses the object in the experiment)",
        format!(
            "{:.1} % ({} / {}); converged regardless of visibility {}",
            100.0 * pb.rate(),
            pb.success,
            pb.runs,
            pb.converged
        ),
        Verdict::NoPaperValue,
        "",
    ));
    r.compare(Comparison::new(
        "converge keeping both visibilities and the joints (96 features)",
        "— (one experiment: converges)",
        format!(
            "{:.1} % keep the nodes ({} / {}), {} also keep the landmark; {} hit a joint limit; largest weight {:.1}",
            100.0 * all.rate(),
            all.success,
            all.runs,
            all.markers_kept,
            all.limit_hits,
            all.max_weight
        ),
        Verdict::NoPaperValue,
        "",
    ));
    let bars = |c: &VariantCounts| 100.0 * c.rate();
    let p = Panel {
        legend: true,
        ..Panel::new(
            "success rate per variant",
            "variant (0: PBVS, 1: + eye-in-hand, 2: 96 features)",
            "%",
        )
        .with(Series::new(
            "success",
            vec![0.0, 1.0, 2.0],
            vec![bars(&pb), bars(&vis), bars(&all)],
        ))
        .with(Series::new("paper, case 1", vec![0.9, 1.1], vec![98.0, 98.0]).color(6))
        .y_range(0.0, 105.0)
        .x_range(-0.3, 2.3)
    };
    save_into(r, &opts.out_dir, "sweep.png", "Success rate (converged with the object kept in view) per variant; the paper's 98 % for case 1", &[p], 1)?;
    Ok(())
}
