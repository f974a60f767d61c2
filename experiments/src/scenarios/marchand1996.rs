//! Marchand, Chaumette & Rizzo 1996, §4.1: positioning a camera carried by
//! a 6-DOF Cartesian robot with respect to one image point (2 features, 4
//! redundant DOF), avoiding joint limits and the wrist singularity with the
//! gradient projection method (`gpm`, eq. 5–6).
//!
//! What is simulated:
//! - the gantry of `kinematics::Gantry6` with the limits of Tables 1–2 and
//!   the camera at the wrist centre (eMc = I), in the plant at 1 kHz;
//! - one point about 1 m in front of the camera; the task is P = (x, y),
//!   P_d = (0, 0) (the image centre), with W = L_P(x, y, Ẑ) cJe and the
//!   depth estimate Ẑ = 2 m while the true depth is about 1 m, as in the
//!   paper. The daemon's task builder uses the measured depth, so this
//!   scenario builds the law's `TickInput` itself (`Rig`);
//! - the laws are the daemon's: `classic` (no avoidance) and `gpm` with the
//!   costs position (eq. 8), velocity (eq. 12), thresholds (eq. 16, ρ = 0.1)
//!   and global (thresholds + K/det(eJe), eq. 22, K = 0.0005, β = 0.4), the
//!   gantry being the robot model of the singularity cost;
//! - a run stops when |P − P_d| < 1 pixel (the paper's criterion).

use super::rig::{normalized_position, Rig};
use super::trace::{joint_columns, numbered};
use super::{converged_text, deg, gantry_plant, RunOptions};
use crate::report::{fmt, Comparison, Report, Table, Verdict};
use faer::{Mat, MatRef};
use kinematics::{interaction, Gantry6, Robot, MAX_DOF};
use servo::classic::ClassicLaw;
use servo::gpm::GpmLaw;
use servo::{
    ConstraintKind, Constraints, ControlLaw, Dims, RobotState, Task, TickInput, TickReport,
};
use sim_plant::{PlantConfig, TargetLayout};
use std::path::Path;
use std::sync::Arc;

/// Scenario names and versions (see `scenarios::all`).
pub const POINT: &str = "marchand1996-point";
pub const OBJECT: &str = "marchand1996-object";

/// Table 1: initial joint position (mm, mm, mm, °, °, °).
pub const Q_INIT_TABLE1: [f64; 6] = [740.0, -241.0, -495.0, 22.0, 3.0, -45.0];
/// Table 1: final positions, position specification.
pub const Q_FINAL_POSITION_TABLE1: [f64; 6] = [244.0, -110.0, -90.0, 0.0, 19.0, -41.0];
/// Table 1: final positions, velocity specification.
pub const Q_FINAL_VELOCITY_TABLE1: [f64; 6] = [135.0, -84.0, -35.0, 0.0, 22.0, -38.0];
/// Table 1: final positions, activation thresholds.
pub const Q_FINAL_THRESHOLDS_TABLE1: [f64; 6] = [601.0, -241.0, -396.0, 127.0, 8.0, -42.0];
/// Table 2: initial joint position (the wrist at its singularity q5 = 90°).
pub const Q_INIT_TABLE2: [f64; 6] = [741.0, 634.0, 170.0, -145.0, 90.0, 83.0];
/// Table 2: final position with thresholds + singularity avoidance.
pub const Q_FINAL_TABLE2: [f64; 6] = [601.0, 501.0, 171.0, -121.0, 101.0, 52.0];

/// Depth used in the interaction matrix, m (the true one is about 1 m).
pub const Z_ESTIMATE_M: f64 = 2.0;
/// True depth of the point at the start, m.
pub const Z_TRUE_M: f64 = 1.0;
/// Gain λ, 1/s (the paper does not give it).
pub const LAMBDA: f64 = 0.5;
/// β of §4.1 and ρ = 10 %.
pub const BETA: f64 = 0.4;
pub const RHO: f64 = 0.1;
/// K of §4.1 and the saturation ε of |det eJe| (eq. 21); for the gantry
/// det eJe = cos q5, so |det| < 0.05 is q5 within 3° of 90°.
pub const K: f64 = 0.0005;
pub const EPSILON: f64 = 0.05;
/// Decay α of the velocity specification (eq. 10), rad/s (not in the paper).
pub const ALPHA: f64 = 1.0;
/// Longest run, s.
pub const MAX_TIME_S: f64 = 90.0;
/// Stop criterion, pixels.
pub const STOP_PX: f64 = 1.0;
/// Position of the point in the camera frame at the start, m (the paper
/// does not give it): chosen among a grid of image positions so that
/// centring it without avoidance drives a joint into its limit.
pub const POINT_TABLE1_C_M: [f64; 3] = [0.15, 0.30, Z_TRUE_M];
/// Same for Table 2's start.
pub const POINT_TABLE2_C_M: [f64; 3] = [0.15, -0.30, Z_TRUE_M];
/// Camera: 640 × 480 px, p = 600 px (the paper's CCD is not specified; a
/// wider field than the Viper's camera keeps the start point in the image).
pub const CAMERA_P_PX: f64 = 600.0;

/// Joint-limit strategy of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// `classic`: no secondary task.
    None,
    /// `gpm`, cost `position` (eq. 7–9).
    Position,
    /// `gpm`, cost `velocity` (eq. 10–14).
    Velocity,
    /// `gpm`, cost `thresholds` (eq. 15–18).
    Thresholds,
    /// `gpm`, cost `global`: thresholds + K/det (eq. 22).
    Global,
}

impl Strategy {
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Thresholds => "thresholds",
            Self::Global => "global",
        }
    }
}

/// One servoing and what it measured.
#[derive(Debug, Clone)]
pub struct Run {
    pub strategy: Strategy,
    /// |P − P_d| < 1 px reached.
    pub converged: bool,
    /// Time of the stop (or of the end), s.
    pub time_s: f64,
    /// |P − P_d| at the end, pixels, and its components.
    pub final_error_px: f64,
    pub final_error_uv_px: [f64; 2],
    /// The plant stopped a joint at a hard limit during the run.
    pub limit_hit: bool,
    /// Joints that touched a hard limit (1-based).
    pub joints_at_limit: Vec<usize>,
    /// Joint positions at the end, in the paper's units (mm, °).
    pub q_final_paper_units: [f64; 6],
    /// Largest |normalized distance| to the middle over the last second.
    pub final_distance: [f64; 6],
    /// Secondary cost at start and end.
    pub h_s_start: f64,
    pub h_s_end: f64,
    pub trace: Table,
}

/// Paper units (mm, °) → SI (m, rad).
pub fn to_si(q: &[f64; 6]) -> [f64; MAX_DOF] {
    let mut out = [0.0; MAX_DOF];
    for i in 0..6 {
        out[i] = if i < 3 { q[i] * 1e-3 } else { deg(q[i]) };
    }
    out
}

/// SI → paper units (mm, °).
pub fn to_paper(q: &[f64]) -> [f64; 6] {
    let mut out = [0.0; 6];
    for i in 0..6 {
        out[i] = if i < 3 { q[i] * 1e3 } else { q[i].to_degrees() };
    }
    out
}

/// The plant: gantry of Tables 1–2, eMc = I, one point at `c_p` (camera
/// frame at q0).
pub fn plant_config(q0_paper: &[f64; 6], c_p: [f64; 3]) -> PlantConfig {
    let mut cfg = gantry_plant(&to_si(q0_paper)[..6]);
    cfg.camera.intrinsics = sim_plant::config::Intrinsics {
        px: CAMERA_P_PX,
        py: CAMERA_P_PX,
        u0: 320.0,
        v0: 240.0,
        width_px: 640.0,
        height_px: 480.0,
    };
    cfg.fixed_camera.enabled = false;
    // One point: a "ring" of one point of diameter 2 cm, the point at
    // (1 cm, 0, 0) of the target frame.
    cfg.target.layout = TargetLayout::Ring;
    cfg.target.n_points = 1;
    cfg.target.size_m = 0.02;
    cfg.target.c_t_o_m = [c_p[0] - 0.01, c_p[1], c_p[2]];
    cfg.target.c_thetau_o_rad = [0.0; 3];
    cfg
}

fn make_law(strategy: Strategy, dims: Dims) -> anyhow::Result<Box<dyn ControlLaw>> {
    let set = |law: &mut dyn ControlLaw, name: &str, v: f64| {
        law.params_mut()
            .set(name, v)
            .map_err(|e| anyhow::anyhow!("{name}: {e:?}"))
    };
    let mut law: Box<dyn ControlLaw> = match strategy {
        Strategy::None => Box::new(ClassicLaw::new(dims)),
        _ => Box::new(GpmLaw::new(dims).with_robot(Arc::new(Gantry6::default()))),
    };
    set(law.as_mut(), "lambda", LAMBDA)?;
    if strategy != Strategy::None {
        let cost = match strategy {
            Strategy::Position => "position",
            Strategy::Velocity => "velocity",
            Strategy::Global => "global",
            _ => "thresholds",
        };
        law.params_mut()
            .set_choice("cost", cost)
            .map_err(|e| anyhow::anyhow!("cost: {e:?}"))?;
        law.params_mut()
            .set_choice("joint_cost", "thresholds")
            .map_err(|e| anyhow::anyhow!("joint_cost: {e:?}"))?;
        set(law.as_mut(), "beta", BETA)?;
        set(law.as_mut(), "rho", RHO)?;
        set(law.as_mut(), "alpha", ALPHA)?;
        set(law.as_mut(), "K", K)?;
        set(law.as_mut(), "epsilon", EPSILON)?;
    }
    Ok(law)
}

/// Columns of a run's CSV.
fn columns() -> Vec<String> {
    let mut c = joint_columns(6);
    c.extend(
        [
            "e_u_px",
            "e_v_px",
            "error_px",
            "h_s",
            "task_rank",
            "projector_rank",
            "depth_m",
            "limit_hit",
        ]
        .map(String::from),
    );
    c.extend(numbered("distance", 6));
    c
}

/// One servoing from `q0_paper` with the point at `c_p`.
pub fn servo(
    strategy: Strategy,
    q0_paper: &[f64; 6],
    c_p: [f64; 3],
    max_time_s: f64,
) -> anyhow::Result<Run> {
    let mut rig = Rig::new(plant_config(q0_paper, c_p))?;
    let dims = Dims {
        max_task: 2,
        max_constraints: 1,
        dof: 6,
    };
    let mut law = make_law(strategy, dims)?;
    let gantry = Gantry6::default();
    let mut w = Mat::<f64>::zeros(2, 6);
    let mut w_d = Mat::<f64>::zeros(2, 6);
    let mut e_j_e_m = Mat::<f64>::zeros(6, 6);
    let mut trace = Table::new(&columns());
    let mut dq = [0.0; 6];
    let mut hit_joints = [false; 6];
    let (mut h_s_start, mut h_s_end) = (f64::NAN, f64::NAN);
    let mut converged = false;
    let mut err_uv = [f64::NAN; 2];
    let mut last_q = [0.0; 6];
    let max_ticks = (max_time_s / rig.plant.period_s()).round() as u64;
    for tick in 0..max_ticks {
        let (joint, sensor) = rig.observe();
        let p = sensor.points[0];
        let cam = sensor.camera;
        err_uv = [p.u_px - cam.u0, p.v_px - cam.v0];
        let err_px = err_uv[0].hypot(err_uv[1]);
        let mut q = [0.0; MAX_DOF];
        q[..6].copy_from_slice(&joint.q[..6]);
        last_q.copy_from_slice(&q[..6]);
        for (i, hit) in hit_joints.iter_mut().enumerate() {
            *hit |= joint.limit_flags[i]
                & (shm_types::limit::AT_LOWER | shm_types::limit::AT_UPPER)
                != 0;
        }
        let seen = Observed {
            time_s: rig.time_s(),
            joint: &joint,
            err_uv,
            depth_m: p.z_m,
        };
        if err_px < STOP_PX {
            converged = true;
            log_row(&mut trace, &seen, &dq, h_s_end, None);
            break;
        }
        // eJe = cJe (eMc = I); W = L_P(x, y, Ẑ) cJe, L at P_d for `j_desired`.
        let e_j_e = gantry.e_j_e(&q);
        let l = interaction::point_xy(p.x, p.y, Z_ESTIMATE_M) * e_j_e;
        let l_d = interaction::point_xy(0.0, 0.0, Z_ESTIMATE_M) * e_j_e;
        for c in 0..6 {
            for r in 0..2 {
                w[(r, c)] = l[(r, c)];
                w_d[(r, c)] = l_d[(r, c)];
            }
            for r in 0..6 {
                e_j_e_m[(r, c)] = e_j_e[(r, c)];
            }
        }
        let e = [p.x, p.y];
        let kinds: [ConstraintKind; 0] = [];
        let input = TickInput {
            time_s: rig.time_s(),
            dt_s: rig.plant.period_s(),
            task: Task {
                e: &e,
                j: w.as_ref(),
                j_desired: w_d.as_ref(),
                px_per_unit: 0.5 * (cam.px + cam.py),
            },
            robot: RobotState {
                q: &q[..6],
                q_min: &joint.q_min[..6],
                q_max: &joint.q_max[..6],
                e_j_e: e_j_e_m.as_ref(),
            },
            constraints: Constraints {
                s: &[],
                lower: &[],
                upper: &[],
                kind: &kinds,
                j: MatRef::from_row_major_slice(&[], 0, 6),
            },
            occluder: None,
        };
        let report: Option<TickReport> = match law.compute(&input, &mut dq) {
            Ok(r) => Some(r),
            Err(_) => {
                dq = [0.0; 6];
                None
            }
        };
        if let Some(r) = report {
            if tick == 0 {
                h_s_start = r.secondary_cost;
            }
            h_s_end = r.secondary_cost;
        }
        if tick % 10 == 0 {
            log_row(&mut trace, &seen, &dq, h_s_end, report);
        }
        rig.apply(&dq);
    }
    let limits = rig.plant.limits();
    let final_distance: [f64; 6] =
        std::array::from_fn(|i| normalized_position(last_q[i], limits.q_min[i], limits.q_max[i]));
    Ok(Run {
        strategy,
        converged,
        time_s: rig.time_s(),
        final_error_px: err_uv[0].hypot(err_uv[1]),
        final_error_uv_px: err_uv,
        limit_hit: rig.plant.limit_hit(),
        joints_at_limit: (0..6).filter(|&i| hit_joints[i]).map(|i| i + 1).collect(),
        q_final_paper_units: to_paper(&last_q),
        final_distance,
        h_s_start,
        h_s_end,
        trace,
    })
}

/// What the plant gave at one tick, as a run's CSV logs it.
struct Observed<'a> {
    time_s: f64,
    joint: &'a shm_types::JointState,
    /// Image error P − P_d, px.
    err_uv: [f64; 2],
    /// True depth of the point, m.
    depth_m: f64,
}

/// One row of the run's CSV (`columns()`): what was seen, the command `dq`
/// and the law's report (NaN ranks without one).
fn log_row(t: &mut Table, seen: &Observed, dq: &[f64; 6], h_s: f64, report: Option<TickReport>) {
    let Observed {
        time_s,
        joint,
        err_uv,
        depth_m,
    } = *seen;
    let mut v = vec![time_s];
    v.extend_from_slice(&joint.q[..6]);
    v.extend_from_slice(dq);
    let (rank, prank) = report.map_or((f64::NAN, f64::NAN), |r| {
        (r.task_rank as f64, r.projector_rank as f64)
    });
    v.extend_from_slice(&[
        err_uv[0],
        err_uv[1],
        err_uv[0].hypot(err_uv[1]),
        h_s,
        rank,
        prank,
        depth_m,
        (joint.plant_flags & shm_types::plant_flag::LIMIT_HIT != 0) as u8 as f64,
    ]);
    for i in 0..6 {
        v.push(normalized_position(
            joint.q[i],
            joint.q_min[i],
            joint.q_max[i],
        ));
    }
    t.push(v);
}

/// The runs of the point experiment (Table 1): no avoidance, then the three
/// joint-limit strategies.
pub fn point(quick: bool) -> anyhow::Result<Vec<Run>> {
    let _ = quick;
    let max_t = MAX_TIME_S;
    [
        Strategy::None,
        Strategy::Position,
        Strategy::Velocity,
        Strategy::Thresholds,
    ]
    .iter()
    .map(|&s| servo(s, &Q_INIT_TABLE1, POINT_TABLE1_C_M, max_t))
    .collect()
}

/// The runs of the object experiment (Table 2): no avoidance, then
/// thresholds + singularity avoidance.
pub fn object(quick: bool) -> anyhow::Result<Vec<Run>> {
    let _ = quick;
    let max_t = MAX_TIME_S;
    [Strategy::None, Strategy::Global]
        .iter()
        .map(|&s| servo(s, &Q_INIT_TABLE2, POINT_TABLE2_C_M, max_t))
        .collect()
}

fn joints_text(q: &[f64; 6]) -> String {
    q.iter()
        .map(|v| format!("{v:.0}"))
        .collect::<Vec<_>>()
        .join(", ")
}

pub(crate) fn point_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = point(opts.quick)?;
    setup_lines(r, &Q_INIT_TABLE1, POINT_TABLE1_C_M);
    write_traces(r, &opts.out_dir, &runs)?;
    let none = &runs[0];
    r.compare(Comparison::new(
        "no avoidance: task achieved?",
        "no (joint limits)",
        outcome_text(none),
        Verdict::graded(none.limit_hit && !none.converged, none.limit_hit),
        if none.limit_hit && none.converged {
            "a joint stops at its hard limit but the plant keeps moving the free joints, so the 2-feature task still converges slowly"
        } else {
            ""
        },
    ));
    for (run, paper) in runs[1..].iter().zip([
        Q_FINAL_POSITION_TABLE1,
        Q_FINAL_VELOCITY_TABLE1,
        Q_FINAL_THRESHOLDS_TABLE1,
    ]) {
        r.compare(Comparison::new(
            format!("{}: task achieved, limits avoided", run.strategy.name()),
            "yes",
            outcome_text(run),
            Verdict::reproduced_if(run.converged && !run.limit_hit),
            "",
        ));
        r.compare(Comparison::new(
            format!("{}: final q (mm, mm, mm, °, °, °)", run.strategy.name()),
            joints_text(&paper),
            joints_text(&run.q_final_paper_units),
            Verdict::Partly,
            "the final position is where the servo stops (< 1 px); it depends on the unknown gain, image position of the point and camera intrinsics, and on the real robot's dynamics",
        ));
    }
    let t = |s: Strategy| {
        runs.iter()
            .find(|x| x.strategy == s)
            .map_or(f64::NAN, |x| x.time_s)
    };
    r.compare(Comparison::new(
        "convergence time, thresholds vs position / velocity",
        "thresholds fastest",
        format!(
            "thresholds {:.1} s, position {:.1} s, velocity {:.1} s",
            t(Strategy::Thresholds),
            t(Strategy::Position),
            t(Strategy::Velocity)
        ),
        Verdict::reproduced_if(
            t(Strategy::Thresholds) <= t(Strategy::Position).min(t(Strategy::Velocity)),
        ),
        "",
    ));
    let vel = &runs[2];
    r.compare(Comparison::new(
        "velocity spec.: h_s over the run",
        "increases",
        format!("{} → {}", fmt(vel.h_s_start, 4), fmt(vel.h_s_end, 4)),
        Verdict::reproduced_if(vel.h_s_end > vel.h_s_start),
        "",
    ));
    let thr = &runs[3];
    let worst = thr
        .final_distance
        .iter()
        .fold(0.0f64, |m, d| m.max(d.abs()));
    let inside = worst <= 0.8 + 1e-3;
    r.compare(Comparison::new(
        "thresholds: joints reach the region inside the activation thresholds (|distance| ≤ 0.8)",
        "yes (Fig. 5c; q1, q3 end on their thresholds)",
        format!("largest |distance| at the stop {worst:.3}"),
        Verdict::graded(inside, worst < 0.9),
        if inside {
            ""
        } else {
            "the visual task reaches 1 px before the secondary task has brought every joint back to its threshold"
        },
    ));
    super::super::figures::marchand_runs(r, &opts.out_dir, &runs)?;
    Ok(())
}

pub(crate) fn object_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = object(opts.quick)?;
    setup_lines(r, &Q_INIT_TABLE2, POINT_TABLE2_C_M);
    r.setup.push(format!(
        "global cost h_s = h_thresholds + K/det(eJe) with K = {K}, β = {BETA}, ε = {EPSILON} (det eJe = cos q5 on this gantry)"
    ));
    write_traces(r, &opts.out_dir, &runs)?;
    let none = &runs[0];
    let with = &runs[1];
    r.compare(Comparison::new(
        "no avoidance: residual error",
        "(17, 7) px, two axes at their maximum",
        format!(
            "({:.0}, {:.0}) px, joints at a limit: {:?}",
            none.final_error_uv_px[0], none.final_error_uv_px[1], none.joints_at_limit
        ),
        if !none.converged && none.limit_hit {
            Verdict::Partly
        } else {
            Verdict::NotReproduced
        },
        if none.converged {
            "the plant stops only the joint at its limit (the real robot stopped the servo); the free joints still complete the 2-feature task, so no residual error remains"
        } else {
            "the residual depends on where the point is in the image and on which joints saturate"
        },
    ));
    r.compare(Comparison::new(
        "thresholds + K/det: task achieved, limits avoided",
        "yes",
        outcome_text(with),
        Verdict::reproduced_if(with.converged && !with.limit_hit),
        "",
    ));
    r.compare(Comparison::new(
        "final q (mm, mm, mm, °, °, °)",
        joints_text(&Q_FINAL_TABLE2),
        joints_text(&with.q_final_paper_units),
        Verdict::Partly,
        "stop at < 1 px; depends on the gain, the point's image position and the robot's dynamics",
    ));
    let q5 = with.q_final_paper_units[4];
    r.compare(Comparison::new(
        "q5 leaves the singularity (90°)",
        "90° → 101°",
        format!("90° → {q5:.1}°"),
        Verdict::reproduced_if((q5 - 90.0).abs() > 3.0),
        "the direction of escape follows the sign of det at the start (det = cos q5 ≥ 0 here)",
    ));
    super::super::figures::marchand_runs(r, &opts.out_dir, &runs)?;
    Ok(())
}

fn setup_lines(r: &mut Report, q0: &[f64; 6], c_p: [f64; 3]) {
    r.setup.push("robot: 6-DOF gantry (kinematics::Gantry6), limits of Tables 1–2, camera at the wrist centre (eMc = I), 640 × 480 px, p = 600 px".into());
    r.setup.push(format!(
        "start q = ({}) (mm, °); the point at ({:.2}, {:.2}, {:.2}) m in the camera frame",
        joints_text(q0),
        c_p[0],
        c_p[1],
        c_p[2]
    ));
    r.setup.push(format!(
        "task: P = (x, y) of the point, P_d = (0, 0); W = L_P(x, y, Ẑ = {Z_ESTIMATE_M} m) cJe while the true depth is ≈ {Z_TRUE_M} m (TickInput built by the scenario)"
    ));
    r.setup.push(format!(
        "laws: classic (no avoidance), gpm (λ = {LAMBDA} 1/s, β = {BETA}, ρ = {RHO}, α = {ALPHA}); plant at 1 kHz, 0.2 m/s and 0.7 rad/s maximum speeds; stop at |P − P_d| < {STOP_PX} px"
    ));
}

/// Each run's trace as `<strategy>.csv`.
fn write_traces(r: &mut Report, dir: &Path, runs: &[Run]) -> anyhow::Result<()> {
    for run in runs {
        r.write_csv(dir, &format!("{}.csv", run.strategy.name()), &run.trace)?;
    }
    Ok(())
}

fn outcome_text(run: &Run) -> String {
    format!(
        "{} in {:.1} s, final error {:.1} px{}",
        converged_text(run.converged),
        run.time_s,
        run.final_error_px,
        if run.limit_hit {
            format!(", hard limit hit by joint(s) {:?}", run.joints_at_limit)
        } else {
            ", no limit hit".into()
        }
    )
}
