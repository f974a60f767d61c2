//! Algorithm 1 of Kermorgant & Chaumette (IROS 2011, T-RO 2014) in closed
//! loop, in lockstep (plant and law in process).
//!
//! - `weighted` (2014 §IV-A b, Fig. 8): the 2-D Cartesian robot of §III-C4
//!   (`cartesian2d` plant, task x → x*, J = I₂) with two walls arranged so
//!   that the robot stops short of the goal. A run that gets stuck in this
//!   local minimum escapes it: α rises while the robot is stalled, the task
//!   then converges with no constraint violated, and α returns towards 1.
//!   The test runs the loop of `kermorgant2014-wall` (`wall_run`) with
//!   Algorithm 1 on or off, at the daemon's 1 kHz (dt = 1 ms).
//! - `fusion` (2011 §III-C2): the one stall of the 2011 sweep (gantry, IBVS,
//!   strict avoidance, 100 Hz with dt = 10 ms in the law's input), through
//!   the daemon's controller (`Sim`): α rises and pushes the joints that
//!   hold the robot back into their activation bands. That minimum is the
//!   IBVS one of a 178° rotation and is not escaped (see the test).
//!
//! α⁺ and α⁻ act per 10 ms of time (`weights::ESCAPE_PERIOD_S`) whatever
//! the tick period. The stall thresholds v_ε (`weighted`) and v_0 (`fusion`)
//! are raised from their default, 1e-4 m/s: α grows only while the velocity
//! commanded with the current α is below the threshold, so the robot creeps
//! out of a local minimum at about that speed, and at 0.1 mm/s a
//! metre-scale scene would take hours.

use experiments::scenarios::kermorgant2011;
use experiments::scenarios::kermorgant2014::{wall_run, Wall, WallSetup};
use experiments::{Sim, StepRow};
use servo::weights::Zones;

/// The daemon's period, s.
const PERIOD_S: f64 = 1e-3;

/// A 2-D scene: walls, start and goal, m.
struct Scene2d {
    walls: Vec<Wall>,
    start: [f64; 2],
    goal: [f64; 2],
}

/// ρ and ρ_a of the distance features, as in 2014 §III-C4 (d^s = 3 m and
/// d^a = 1 m for d* = 4 m).
const RHO: f64 = 3.0 / 8.0;
const RHO_A: f64 = 1.0 / 8.0;
/// v_ε of eq. (46) for the 2-D runs, m/s: 2 % of the robot's nominal 1 m/s.
const V_EPSILON_2D: f64 = 0.02;
/// Converged: ‖x − x*‖ below this, m.
const CONVERGED_M: f64 = 1e-3;

/// The 2-D scene of the `weighted` test: a shelf and a ramp.
///
/// The robot starts below both walls and the goal is above and to the left
/// of them. Heading up and left, the robot meets the ramp, which pushes it
/// right, and stops under the right end of the shelf: the main task pulls it
/// up and left, the two walls push it down and right, and the law is at rest
/// about 4.1 m from the goal. The way out is 0.1 m to the right, past the
/// shelf's end, from where the main task takes the robot over the shelf.
/// The walls come from a random search over two-wall scenes (rounded); each
/// distance lives in [0, 2d*] with d* the middle.
fn shelf_and_ramp() -> Scene2d {
    Scene2d {
        walls: vec![
            // The shelf, rising slightly to the right: d^s = 0.375 m, d^a = 0.125 m.
            Wall {
                a: [-1.6, 0.9],
                b: [0.9, 1.15],
                d_star: 0.5,
            },
            // The ramp: d^s = 1.125 m, d^a = 0.375 m.
            Wall {
                a: [-1.9, -1.5],
                b: [0.2, 1.3],
                d_star: 1.5,
            },
        ],
        start: [1.3, -4.5],
        goal: [-1.2, 4.5],
    }
}

/// What a run logged, one entry per tick.
struct Trace {
    t_s: Vec<f64>,
    error: Vec<f64>,
    /// ‖eJe q̇‖ of the command, m/s.
    speed: Vec<f64>,
    alpha: Vec<f64>,
    /// Smallest distance to each wall over the run, m.
    min_distance: Vec<f64>,
    /// First time the error fell below `CONVERGED_M`, s.
    converged_s: Option<f64>,
}

impl Trace {
    fn max_alpha(&self) -> (f64, f64) {
        self.alpha
            .iter()
            .zip(&self.t_s)
            .fold((1.0, 0.0), |m, (a, t)| if *a > m.0 { (*a, *t) } else { m })
    }

    /// Index of the first tick at or after `t_s`.
    fn index_at(&self, t_s: f64) -> usize {
        self.t_s.partition_point(|t| *t < t_s)
    }

    fn value_at(v: &[f64], i: usize) -> f64 {
        v[i.min(v.len() - 1)]
    }
}

/// Runs the `weighted` law on the 2-D Cartesian robot for `max_time_s`
/// (`kermorgant2014::wall_run`, on past convergence).
fn run_weighted(scene: &Scene2d, escape: bool, max_time_s: f64) -> Trace {
    let run = wall_run(&WallSetup {
        name: "shelf and ramp".into(),
        start: scene.start,
        goal: scene.goal,
        walls: scene.walls.clone(),
        rho: RHO,
        rho_a: RHO_A,
        minimal: true,
        adaptive: false,
        lambda: 1.0,
        period_s: PERIOD_S,
        max_time_s,
        escape_v_epsilon: Some(V_EPSILON_2D).filter(|_| escape),
        stop_when_converged: false,
    })
    .expect("valid 2-D run");
    let col = |c| run.trace.column(c);
    let (t_s, error) = (col("t_s"), col("error_m"));
    let speed = col("dx")
        .iter()
        .zip(col("dy"))
        .map(|(x, y)| x.hypot(y))
        .collect();
    let converged_s = error
        .iter()
        .zip(&t_s)
        .find(|(e, _)| **e < CONVERGED_M)
        .map(|(_, t)| *t);
    Trace {
        t_s,
        error,
        speed,
        alpha: run.alpha,
        min_distance: run.min_distance,
        converged_s,
    }
}

#[test]
fn weighted_escapes_the_shelf_and_ramp_minimum_that_traps_it_without_algorithm_1() {
    let scene = shelf_and_ramp();
    let activation: Vec<f64> = scene
        .walls
        .iter()
        .map(|w| Zones::new(0.0, 2.0 * w.d_star, RHO, RHO_A).act_lower)
        .collect();

    // Without the escape: at rest far from the goal for the last 20 of 30 s.
    let off = run_weighted(&scene, false, 30.0);
    let late = off.index_at(10.0);
    let off_err_min = off.error[late..]
        .iter()
        .fold(f64::INFINITY, |m, e| m.min(*e));
    let off_speed_max = off.speed[late..].iter().fold(0.0f64, |m, v| m.max(*v));
    println!(
        "weighted, escape off: error {:.3} m at 30 s (min {off_err_min:.3} m over 10–30 s), \
         max speed {off_speed_max:.2e} m/s over 10–30 s, min distances {:?} m",
        off.error[off.error.len() - 1],
        off.min_distance
    );
    assert!(
        off.converged_s.is_none() && off_err_min > 3.0,
        "without Algorithm 1 the robot stays more than 3 m from the goal from 10 s to 30 s: \
         min error {off_err_min:.3} m"
    );
    assert!(
        off_speed_max < 1e-3,
        "and it is at rest there (a local minimum, not a slow approach): max speed {off_speed_max:.2e} m/s"
    );
    assert!(
        off.alpha.iter().all(|a| *a == 1.0),
        "α stays 1 with the escape off"
    );
    let stuck_error = off.error[off.error.len() - 1];

    // With the escape.
    let on = run_weighted(&scene, true, 40.0);
    let first = on
        .alpha
        .iter()
        .position(|a| *a > 1.0)
        .expect("Algorithm 1 detects the stall (α > 1)");
    let (alpha_max, t_alpha_max) = on.max_alpha();
    let i_max = on.index_at(t_alpha_max);
    let converged_s = on.converged_s;
    let t_free = on
        .error
        .iter()
        .zip(&on.t_s)
        .skip(first)
        .find(|(e, _)| **e < stuck_error - 1.0)
        .map(|(_, t)| *t);
    let alpha_at_convergence =
        converged_s.map_or(f64::NAN, |t| Trace::value_at(&on.alpha, on.index_at(t)));
    let alpha_end = on.alpha[on.alpha.len() - 1];
    println!(
        "weighted, escape on: stall detected at {:.2} s ({:.3} m from the goal), \
         max α {alpha_max:.1} at {t_alpha_max:.2} s, 1 m closer than the stall at {t_free:?} s, \
         converged at {converged_s:?} s (α {alpha_at_convergence:.3}), α {alpha_end:.4} and error \
         {:.2e} m at 40 s, min distances {:?} m (activation bounds {activation:?} m)",
        on.t_s[first],
        on.error[first],
        on.error[on.error.len() - 1],
        on.min_distance
    );
    assert!(
        (on.error[first] - stuck_error).abs() < 0.1,
        "the stall is detected at the minimum that traps the run without escape: \
         {:.3} m vs {stuck_error:.3} m from the goal",
        on.error[first]
    );
    assert!(
        alpha_max > 30.0,
        "α rises well above 1 while the robot is stuck: max α = {alpha_max:.2}"
    );
    assert!(
        on.error[i_max] > stuck_error - 0.5,
        "α peaks before the robot has left the minimum: error {:.3} m at the peak",
        on.error[i_max]
    );
    let converged_s = converged_s.unwrap_or_else(|| {
        panic!(
            "the task converges after the escape: error {:.3} m at 40 s, max α {alpha_max:.2}",
            on.error[on.error.len() - 1]
        )
    });
    assert!(
        converged_s > t_alpha_max,
        "convergence ({converged_s:.2} s) follows the rise of α (peak at {t_alpha_max:.2} s)"
    );
    for (k, (d, d_a)) in on.min_distance.iter().zip(&activation).enumerate() {
        assert!(
            d > d_a,
            "wall {k}: the robot never comes nearer than the activation bound d^a = {d_a} m \
             (min distance {d:.3} m), let alone the wall"
        );
    }
    assert!(
        alpha_at_convergence < alpha_max / 10.0 && alpha_end < 1.01,
        "α relaxes towards 1 once the robot moves again: {alpha_at_convergence:.3} at \
         convergence, {alpha_end:.4} at the end (peak {alpha_max:.1})"
    );
}

// -------------------------------------------------------------- fusion ---

/// Start 596 of the 2011 sweep's space-filling design (gantry, IBVS of 4
/// points, strict avoidance): the camera must turn back by 178° about its
/// optical axis and retreats until joints 2 and 3 stop it beyond their
/// activation bounds.
const SWEEP_START_596: [f64; kinematics::MAX_DOF] = [
    -0.6398046875,
    -0.13724279835390946,
    -0.445392,
    -0.001439296925842548,
    1.0170050598163054,
    2.7733814072086505,
    0.0,
];

/// Runs start 596 of the 2011 sweep with `fusion` for `max_time_s`, one row per tick.
fn run_fusion(escape: bool, v_0: f64, max_time_s: f64) -> Vec<StepRow> {
    let cfg = kermorgant2011::sweep_config(&SWEEP_START_596)
        .choice("escape", if escape { "on" } else { "off" })
        .param("v_0", v_0);
    let period_s = cfg.plant.period_s;
    let mut sim = Sim::new(cfg).expect("valid sweep configuration");
    // The law's dt is the controller's period: make it the plant's.
    sim.ctl.config.period_ns = (period_s * 1e9).round() as u64;
    let ticks = (max_time_s / period_s).round() as usize;
    (0..ticks).map(|_| sim.step()).collect()
}

/// v_0 of Algorithm 1 for the gantry run, m/s and rad/s (as v_ε in 2-D;
/// 0.05 would already count the slow end of the approach as a stall).
const V_0_GANTRY: f64 = 0.02;

/// Position of joint `i` in its lower activation band: 0 at q^{s−}, 1 at
/// q^{a−} (ρ = 0.1, ρ_a = 0.05 as in the sweep), above 1 beyond q^{a−}.
fn lower_band_position(q: f64, i: usize) -> f64 {
    let (lo, hi) = kermorgant2011::sweep_limits();
    let z = Zones::new(lo[i], hi[i], 0.1, 0.05);
    (z.safe_lower - q) / (z.safe_lower - z.act_lower)
}

/// The stall of start 596 is the IBVS local minimum of a 178° rotation about
/// the optical axis (the camera retreats until joints 2 and 3 stop it):
/// raising the joint weights moves those joints back from their limits but
/// cannot remove that minimum, so the run does not converge and this test
/// checks only what α does there — it rises while the robot is stalled, and
/// the weights it scales bring both joints back from beyond q^a into the
/// first half of their bands, without a hard limit.
#[test]
fn fusion_raises_alpha_at_a_sweep_stall_and_pushes_the_blocking_joints_back_into_their_bands() {
    // Without the escape: at rest 299 px from the goal, joints 2 and 3 held
    // past their activation bounds q^{a−} (μ = 1, weights ≈ 2).
    let off = run_fusion(false, V_0_GANTRY, 60.0);
    let end = off[off.len() - 1];
    let late = &off[3 * off.len() / 4..];
    let off_speed = late
        .iter()
        .map(|r| r.dq[..6].iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0f64, f64::max);
    let off_band = [
        lower_band_position(end.q[1], 1),
        lower_band_position(end.q[2], 2),
    ];
    println!(
        "fusion, escape off: error {:.1} px at 60 s, max |q̇| {off_speed:.2e} over 45–60 s, \
         joints 2, 3 at {off_band:.3?} of their bands (0 = q^s, 1 = q^a), max weight {:.2}",
        end.error_px, end.max_weight
    );
    assert!(
        late.iter().all(|r| r.error_px > 250.0) && off_speed < 1e-3,
        "without Algorithm 1 the servoing stops more than 250 px from the goal: \
         {:.1} px, max |q̇| {off_speed:.2e}",
        end.error_px
    );
    assert!(
        off_band.iter().all(|b| *b > 1.0) && end.max_weight > 1.0,
        "the joint limits hold it there: joints 2, 3 past q^a ({off_band:.3?}), weight {:.2}",
        end.max_weight
    );
    assert!(
        off.iter().all(|r| r.alpha == 1.0),
        "α stays 1 with the escape off"
    );
    let stuck_px = end.error_px;

    let on = run_fusion(true, V_0_GANTRY, 60.0);
    let first = on
        .iter()
        .position(|r| r.alpha > 1.0)
        .expect("Algorithm 1 detects the stall (α > 1)");
    let alpha_max = on.iter().fold(1.0f64, |m, r| m.max(r.alpha));
    let end = on[on.len() - 1];
    let on_band = [
        lower_band_position(end.q[1], 1),
        lower_band_position(end.q[2], 2),
    ];
    let hit = on.iter().any(|r| r.limit_hit);
    println!(
        "fusion, escape on: stall detected at {:.2} s ({:.1} px), max α {alpha_max:.1}, \
         α {:.2} at 60 s, joints 2, 3 at {on_band:.3?} of their bands, error {:.1} px, \
         limit hit {hit}",
        on[first].t_s, on[first].error_px, end.alpha, end.error_px
    );
    assert!(
        (on[first].error_px - stuck_px).abs() < 20.0,
        "the stall is detected at the minimum of the run without escape: {:.1} px vs {stuck_px:.1} px",
        on[first].error_px
    );
    assert!(
        alpha_max > 5.0,
        "α rises while the robot is stalled: max α {alpha_max:.2}"
    );
    assert!(
        on_band.iter().all(|b| *b < 0.6 && *b > 0.0),
        "α brings joints 2 and 3 back from beyond q^a into their bands: {on_band:.3?} \
         (from {off_band:.3?})"
    );
    assert!(!hit, "no hard joint limit is reached");
}
