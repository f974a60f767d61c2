//! Closed-loop tests of the constraint-fusion schemes (issue 4): `fusion`
//! (Kermorgant & Chaumette 2011) and `weighted` (Kermorgant & Chaumette 2014)
//! against `classic`, in lockstep on the simulated Viper s850 (plant and
//! controller in process, the code the daemon runs).
//!
//! - Joint limits: the 4-point IBVS task of the default scene, with narrow
//!   limits around the start pose such that the straight IBVS path drives
//!   joint 2 into its lower limit (as in the redundancy tests of issue 3).
//! - Visibility: a PBVS task (translation + θu) whose straight 3-D camera path
//!   takes target points out of the image (the 2014 paper's case 0, §V-A);
//!   `weighted` with the eye-in-hand visibility constraints (ρ = 5 %) keeps
//!   all four in view (case 1, §V-B).

use experiments::{Outcome, Sim, SimConfig, StepRow};
use servo::task::TaskKind;

/// Narrow joint limits around the default start q0 = (0, −1.2, 2.7, 0, 1, 0)
/// rad: joint 2 starts 0.02 rad (6 % of its range) above its lower limit,
/// and the straight IBVS path to the default desired pose takes it to
/// −1.253 rad before it returns to −1.177 rad at the goal. The goal is inside
/// every safe interval (ρ = 10 %).
const Q_MIN: [f64; 6] = [-0.4, -1.22, 2.5, -0.3, 0.2, -0.3];
const Q_MAX: [f64; 6] = [0.3, -0.9, 3.4, 0.6, 1.2, 0.3];

/// 1 kHz ticks: 30 s of simulated time at most.
const MAX_TICKS: u64 = 30_000;
/// Convergence: RMS image error below this for 50 ticks, px.
const THRESHOLD_PX: f64 = 0.5;

/// The joint-limit scene: default target and desired pose, narrow limits,
/// no eye-to-hand camera (its markers would add unrelated constraints).
fn joint_limit_config(scheme: &str) -> SimConfig {
    let mut cfg = SimConfig::new(scheme);
    cfg.plant.limits.q_min = Some(Q_MIN.to_vec());
    cfg.plant.limits.q_max = Some(Q_MAX.to_vec());
    cfg.plant.fixed_camera.enabled = false;
    cfg.task.eye_to_hand_constraints = false;
    cfg
}

/// Smallest distance of any joint to its limits over a run, fraction of the range.
fn min_limit_distance(rows: &[StepRow]) -> f64 {
    rows.iter()
        .flat_map(|r| r.joint_limit_distance[..6].iter().copied())
        .fold(f64::INFINITY, f64::min)
}

fn run(cfg: SimConfig, max_ticks: u64) -> (Outcome, Vec<StepRow>) {
    let mut sim = Sim::new(cfg).expect("valid simulation configuration");
    let mut rows = Vec::with_capacity(max_ticks as usize);
    let out = sim.run(max_ticks, THRESHOLD_PX, |r| rows.push(*r));
    (out, rows)
}

fn summary(name: &str, o: &Outcome, rows: &[StepRow]) {
    println!(
        "{name}: converged={} ticks={} final_error={:.3} px limit_hit={} \
         min_limit_distance={:.3} min_visible={} max_weight={:.3} max_alpha={:.3}",
        o.converged,
        o.ticks,
        o.final_error_px,
        o.limit_hit,
        min_limit_distance(rows),
        o.min_visible_points,
        o.max_weight,
        o.max_alpha
    );
}

#[test]
fn fusion_and_weighted_reach_the_goal_inside_narrow_joint_limits_where_classic_hits_one() {
    let (classic, classic_rows) = run(joint_limit_config("classic"), MAX_TICKS);
    summary("classic", &classic, &classic_rows);
    assert!(
        classic.limit_hit,
        "the straight IBVS path must drive a joint into its limit (min distance {:.4})",
        min_limit_distance(&classic_rows)
    );
    let first_hit = classic_rows.iter().position(|r| r.limit_hit);
    let stopped = first_hit.map(|k| classic_rows[k].q[1]);
    assert_eq!(
        stopped,
        Some(Q_MIN[1]),
        "joint 2 is the one stopped on its lower limit"
    );

    for scheme in ["fusion", "weighted"] {
        let (o, rows) = run(joint_limit_config(scheme), MAX_TICKS);
        summary(scheme, &o, &rows);
        assert!(
            o.converged,
            "{scheme} converges ({:.3} px after {} ticks)",
            o.final_error_px, o.ticks
        );
        assert!(!o.limit_hit, "{scheme} never touches a joint limit");
        assert_eq!(o.fault_ticks, 0, "{scheme} runs without a fault");
        let margin = min_limit_distance(&rows);
        assert!(
            margin > 0.02,
            "{scheme} keeps every joint more than 2 % of its range from its limits, got {margin:.4}"
        );
        assert!(
            o.max_weight > 0.0,
            "{scheme} avoided the limit by weighting the joint feature (max weight {})",
            o.max_weight
        );
        assert!(
            rows.iter().any(|r| r.active_constraints > 0),
            "{scheme} reports an active constraint while avoiding"
        );
    }
}

/// Target pose at q0 for the visibility test: 0.1 m to the right, 0.6 m
/// away, turned by ≈ 1.3 rad (θu = (0.6, −0.6, 1.0)). PBVS to the default
/// c*Mo (centred, facing, 0.5 m) then swings two points out of the image.
const VIS_C_T_O_M: [f64; 3] = [0.1, 0.0, 0.6];
const VIS_C_THETAU_O_RAD: [f64; 3] = [0.6, -0.6, 1.0];

fn visibility_config(scheme: &str) -> SimConfig {
    let mut cfg = SimConfig::new(scheme).param("lambda", 1.0);
    cfg.plant.target.c_t_o_m = VIS_C_T_O_M;
    cfg.plant.target.c_thetau_o_rad = VIS_C_THETAU_O_RAD;
    cfg.plant.fixed_camera.enabled = false;
    cfg.task.kind = TaskKind::Pbvs;
    cfg.task.eye_to_hand_constraints = false;
    cfg
}

/// Signed distance of the worst point to the image border (negative: outside), px.
fn border_margin(r: &StepRow, width: f64, height: f64) -> f64 {
    r.points_px[..r.n_points]
        .iter()
        .map(|p| p[0].min(width - p[0]).min(p[1]).min(height - p[1]))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn weighted_keeps_every_point_in_the_image_where_classic_pbvs_loses_two() {
    let cam = SimConfig::new("classic").plant.camera.intrinsics;
    let (w, h) = (cam.width_px, cam.height_px);
    let (classic, classic_rows) = run(visibility_config("classic"), MAX_TICKS);
    let (weighted, weighted_rows) = run(visibility_config("weighted"), MAX_TICKS);
    let worst = |rows: &[StepRow]| {
        rows.iter()
            .map(|r| border_margin(r, w, h))
            .fold(f64::INFINITY, f64::min)
    };
    let (classic_margin, weighted_margin) = (worst(&classic_rows), worst(&weighted_rows));
    summary("classic", &classic, &classic_rows);
    summary("weighted", &weighted, &weighted_rows);
    println!(
        "worst border margin: classic {classic_margin:.1} px, weighted {weighted_margin:.1} px"
    );

    assert_eq!(
        classic_rows.first().map(|r| r.visible_points),
        Some(4),
        "all four points are visible at the start"
    );
    assert!(
        classic.converged,
        "classic PBVS still reaches the pose ({:.3} px), only blind",
        classic.final_error_px
    );
    assert!(
        classic.min_visible_points <= 2,
        "classic PBVS loses at least two points, fewest visible {}",
        classic.min_visible_points
    );
    assert!(
        classic_margin < -20.0,
        "a point leaves the image by more than 20 px under classic, worst margin {classic_margin:.1} px"
    );
    assert!(
        weighted.converged,
        "weighted converges ({:.3} px after {} ticks)",
        weighted.final_error_px, weighted.ticks
    );
    assert_eq!(weighted.fault_ticks, 0, "weighted runs without a fault");
    assert_eq!(
        weighted.min_visible_points, 4,
        "weighted keeps all four points visible on every tick"
    );
    assert!(
        weighted_margin > 0.0,
        "every point stays inside the image under weighted, worst margin {weighted_margin:.1} px"
    );
    assert!(
        weighted.max_weight > 0.0,
        "the visibility constraints were active (max weight {})",
        weighted.max_weight
    );
}
