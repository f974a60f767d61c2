//! Closed-loop tests of the redundancy schemes (issue 3): `gpm` (Marchand,
//! Chaumette & Rizzo 1996) and `directional` (Mansard & Chaumette 2005), in
//! lockstep on the simulated Viper s850 (plant and controller in process,
//! the code the daemon runs).
//!
//! - Full-rank task near a joint limit, Mansard 2005 §V-A: the 4-point IBVS
//!   task (8 features, rank 6) leaves no null space, so the classical
//!   projector I − W⁺W is zero and `gpm` follows the straight IBVS path into
//!   the joint limit, while the directional projector frees the directions
//!   along which the error may decrease faster, enough to avoid it. Writes
//!   `experiments/output/closed_loop/gpm_vs_directional.png`.
//! - Occlusion, Mansard 2005 §V-B in spirit: an occluding sphere sweeps
//!   across the target during the servo; `directional` with the occlusion
//!   cost keeps the target farther from it in the image than `classic`.

use experiments::plot::{self, Panel, Series};
use experiments::{Outcome, Sim, SimConfig, StepRow};
use std::path::PathBuf;

/// Narrow joint limits around the default start q0 = (0, −1.2, 2.7, 0, 1, 0)
/// rad: joint 2 starts 0.02 rad (6 % of its range, inside the ρ = 10 %
/// activation band) above its lower limit −1.22 rad, and the straight IBVS
/// path to the default desired pose (target centred 0.5 m ahead) takes it
/// down to −1.253 rad before it returns to −1.177 rad at the goal. The goal
/// configuration is inside every activation threshold.
const Q_MIN: [f64; 6] = [-0.4, -1.22, 2.5, -0.3, 0.2, -0.3];
const Q_MAX: [f64; 6] = [0.3, -0.9, 3.4, 0.6, 1.2, 0.3];

/// 1 kHz ticks: 30 s of simulated time at most.
const MAX_TICKS: u64 = 30_000;
/// Convergence: RMS image error below this for 50 ticks, px.
const THRESHOLD_PX: f64 = 0.5;
/// Gain of the directional joint-limit force z = −k ∇V (eq. 27–29), rad/s.
/// With ranges of 0.3–1 rad the default 1 gives |z| ≤ 0.1 rad/s at a
/// threshold; 10 makes the force comparable to the task's joint speeds.
const K_JOINT: f64 = 10.0;

fn joint_limit_config(scheme: &str) -> SimConfig {
    let mut cfg = SimConfig::new(scheme);
    cfg = match scheme {
        "gpm" => cfg.choice("cost", "thresholds"),
        "directional" => cfg.choice("cost", "joint_limits").param("k_joint", K_JOINT),
        _ => cfg,
    };
    cfg.plant.limits.q_min = Some(Q_MIN.to_vec());
    cfg.plant.limits.q_max = Some(Q_MAX.to_vec());
    cfg.plant.fixed_camera.enabled = false;
    cfg
}

fn run(cfg: SimConfig) -> (Outcome, Vec<StepRow>) {
    let mut sim = Sim::new(cfg).expect("valid simulation configuration");
    let mut rows = Vec::with_capacity(MAX_TICKS as usize);
    let out = sim.run(MAX_TICKS, THRESHOLD_PX, |r| rows.push(*r));
    (out, rows)
}

/// Smallest distance of any joint to its limits over a run, fraction of the range.
fn min_limit_distance(rows: &[StepRow]) -> f64 {
    rows.iter()
        .flat_map(|r| r.joint_limit_distance[..6].iter().copied())
        .fold(f64::INFINITY, f64::min)
}

fn summary(name: &str, o: &Outcome, rows: &[StepRow]) {
    let free = rows.iter().map(|r| r.projector_rank).max().unwrap_or(0);
    println!(
        "{name}: converged={} ticks={} final_error={:.3} px limit_hit={} \
         min_limit_distance={:.3} max_free_directions={free} max_alpha={:.3}",
        o.converged,
        o.ticks,
        o.final_error_px,
        o.limit_hit,
        min_limit_distance(rows),
        o.max_alpha
    );
}

/// Joint positions normalized to their range, (q − q_min)/(q_max − q_min), every 20 ticks.
fn normalized_joints(rows: &[StepRow]) -> Vec<Series> {
    (0..6)
        .map(|i| {
            let pts = rows
                .iter()
                .step_by(20)
                .map(|r| (r.t_s, (r.q[i] - Q_MIN[i]) / (Q_MAX[i] - Q_MIN[i])))
                .collect();
            Series::new(format!("q{}", i + 1), pts)
        })
        .collect()
}

fn figure_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("experiments/output/closed_loop/gpm_vs_directional.png")
}

#[test]
fn gpm_runs_into_a_joint_limit_on_a_full_rank_task_and_directional_avoids_it() {
    let (gpm, gpm_rows) = run(joint_limit_config("gpm"));
    let (dir, dir_rows) = run(joint_limit_config("directional"));
    summary("gpm", &gpm, &gpm_rows);
    summary("directional", &dir, &dir_rows);

    assert!(
        gpm_rows.iter().all(|r| r.task_rank == 6),
        "the 4-point task constrains all six joints on every tick"
    );
    assert!(
        gpm_rows.iter().all(|r| r.projector_rank == 0),
        "with a rank-6 task the classical projector I − W⁺W is zero"
    );
    assert!(
        gpm.limit_hit,
        "gpm cannot avoid the limit: the plant stops a joint on it (min distance {:.4})",
        min_limit_distance(&gpm_rows)
    );
    let first_hit = gpm_rows
        .iter()
        .position(|r| r.limit_hit)
        .expect("a tick with the limit flag");
    assert_eq!(
        gpm_rows[first_hit].q[1], Q_MIN[1],
        "joint 2 is the one stopped on its lower limit (tick {first_hit})"
    );

    assert!(
        dir.converged,
        "directional converges ({:.3} px after {} ticks)",
        dir.final_error_px, dir.ticks
    );
    assert!(!dir.limit_hit, "directional never touches a joint limit");
    assert_eq!(dir.fault_ticks, 0, "directional runs without a fault");
    let margin = min_limit_distance(&dir_rows);
    assert!(
        margin > 0.03,
        "directional keeps every joint more than 3 % of its range from its limits, got {margin:.4}"
    );
    let free_at_start = dir_rows.first().map_or(0, |r| r.projector_rank);
    assert!(
        free_at_start >= 3,
        "while e ≠ 0 the directional projector frees directions of the full-rank task, got {free_at_start}"
    );
    assert!(
        dir.ticks < gpm.ticks,
        "the freed directions also speed the task up ({} vs {} ticks)",
        dir.ticks,
        gpm.ticks
    );

    let path = figure_path();
    let title = |name: &str, o: &Outcome, rows: &[StepRow]| {
        format!(
            "{name}: {} — min distance to a limit {:.1} % of the range",
            if o.limit_hit {
                "joint limit hit"
            } else {
                "no limit touched"
            },
            100.0 * min_limit_distance(rows)
        )
    };
    let charts = [
        Panel::new(
            &title("gpm (cost: thresholds)", &gpm, &gpm_rows),
            "t (s)",
            "(q − q_min)/(q_max − q_min)",
            normalized_joints(&gpm_rows),
        ),
        Panel::new(
            &title("directional (cost: joint_limits)", &dir, &dir_rows),
            "t (s)",
            "(q − q_min)/(q_max − q_min)",
            normalized_joints(&dir_rows),
        ),
    ]
    .map(|p| {
        // Room right of the curves for the legend.
        let t_end = gpm_rows.len().max(dir_rows.len()) as f64 * 1e-3;
        p.x_range(0.0, 1.2 * t_end)
            .y_range(-0.05, 1.05)
            .guide(0.0)
            .guide(0.1)
            .guide(0.9)
            .guide(1.0)
    });
    plot::panels(&path, &charts).expect("figure written");
    let png = std::fs::read(&path).expect("figure readable");
    assert!(png.starts_with(b"\x89PNG"), "{} is a PNG", path.display());
    println!("figure: {} ({} bytes)", path.display(), png.len());
}

/// The occluder: a 3 cm sphere 0.3 m in front of the target plane, sweeping
/// along the target's x axis from −0.35 m to 0.35 m and back every 8 s,
/// across the middle of the square while the camera approaches.
fn occlusion_config(scheme: &str) -> SimConfig {
    let mut cfg = SimConfig::new(scheme);
    if scheme == "directional" {
        cfg = cfg.choice("cost", "occlusion").param("k_occlusion", 2.0);
    }
    cfg.plant.occluder.enabled = true;
    cfg.plant.occluder.o_p_start_m = [-0.35, 0.0, -0.3];
    cfg.plant.occluder.o_p_end_m = Some([0.35, 0.0, -0.3]);
    cfg.plant.occluder.period_s = 8.0;
    cfg.plant.fixed_camera.enabled = false;
    cfg
}

/// How an occlusion run ended.
struct OcclusionRun {
    converged: bool,
    ticks: u64,
    final_error_px: f64,
    /// Smallest image distance between the occluder's centre and the
    /// nearest target point over the run, px.
    min_distance_px: f64,
}

/// Runs until converged (as `Sim::run`: 50 ticks below the threshold) or
/// `MAX_TICKS`, measuring the occluder distance on the plant's true image.
fn occlusion_run(scheme: &str) -> OcclusionRun {
    let mut sim = Sim::new(occlusion_config(scheme)).expect("valid simulation configuration");
    let mut run = OcclusionRun {
        converged: false,
        ticks: 0,
        final_error_px: f64::NAN,
        min_distance_px: f64::INFINITY,
    };
    let mut below = 0;
    while run.ticks < MAX_TICKS && below < 50 {
        let row = sim.step();
        run.ticks += 1;
        run.final_error_px = row.error_px;
        let s = sim.plant.sensor_sample();
        let c = s.occluder.centre;
        if s.occluder.present == 1 && c.z_m > 0.0 {
            for p in s.points() {
                run.min_distance_px = run
                    .min_distance_px
                    .min((p.u_px - c.u_px).hypot(p.v_px - c.v_px));
            }
        }
        below = if row.fault == 0 && row.error_px < THRESHOLD_PX {
            below + 1
        } else {
            0
        };
    }
    run.converged = below >= 50;
    run
}

#[test]
fn directional_with_the_occlusion_cost_keeps_the_target_farther_from_a_passing_occluder() {
    let classic = occlusion_run("classic");
    let dir = occlusion_run("directional");
    for (name, r) in [("classic", &classic), ("directional", &dir)] {
        println!(
            "{name}: converged={} ticks={} final_error={:.3} px min_occluder_distance={:.1} px",
            r.converged, r.ticks, r.final_error_px, r.min_distance_px
        );
    }
    let (classic_d, dir_d) = (classic.min_distance_px, dir.min_distance_px);
    assert!(
        classic.converged,
        "classic converges too: the occluder passes between the points ({:.3} px)",
        classic.final_error_px
    );
    assert!(
        classic_d.is_finite() && classic_d < 150.0,
        "the occluder passes within 150 px of a target point under classic, got {classic_d:.1} px"
    );
    assert!(
        dir.converged,
        "directional converges with the occluder passing ({:.3} px after {} ticks)",
        dir.final_error_px, dir.ticks
    );
    assert!(
        dir_d > classic_d + 25.0,
        "directional keeps the occluder more than 25 px farther: {dir_d:.1} vs {classic_d:.1} px"
    );
}
