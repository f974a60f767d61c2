//! Command shaping in the controller (`[shaping]`, `servo::shaping`): a
//! closed loop of `Controller` and the simulated Viper, with the camera of
//! issue 23 (30 Hz, 40 ms late) and hold-last features, whose command is a
//! staircase. With Franka's limits on, every per-tick velocity step stays
//! within A·dt and every change of step within J·dt², the telemetry flags
//! the shaped ticks, and the error still falls.

use daemon::controller::{Controller, ControllerConfig};
use daemon::param_value::ParamValue;
use servo::prediction::FeaturePrediction;
use servo::shaping::ShapingLimits;
use servo::task::TaskConfig;
use shm_types::SensorSample;
use sim_plant::frames::FrameTiming;
use sim_plant::{Plant, PlantConfig, Stamp};

const DT: f64 = 1e-3;
const TICKS: u64 = 3000;

/// What one run shows.
struct Run {
    /// Largest |q̇_k − q̇_{k−1}| of one joint over fault-free ticks, rad/s.
    max_step: f64,
    /// Largest |Δq̇_k − Δq̇_{k−1}|, rad/s.
    max_step_change: f64,
    shaped_ticks: u64,
    first_px: f64,
    last_px: f64,
}

fn run(shaping: Option<ShapingLimits>) -> Run {
    let cfg = ControllerConfig {
        initial_scheme: "classic".into(),
        prediction: FeaturePrediction::None,
        shaping,
        blend_s: 0.0,
        ..ControllerConfig::default()
    };
    let mut ctl = Controller::new(cfg, TaskConfig::default()).expect("controller");
    ctl.apply_param("classic", "lambda", &ParamValue::Number(1.0))
        .expect("λ = 1");
    let mut plant = Plant::new(PlantConfig::default()).expect("plant");
    plant.set_frame_timing(Some(FrameTiming::new(30.0, 40.0).expect("timing")));
    let mut held: Option<SensorSample> = None;
    let mut prev: Option<([f64; 7], [f64; 7])> = None;
    let mut r = Run {
        max_step: 0.0,
        max_step_change: 0.0,
        shaped_ticks: 0,
        first_px: f64::NAN,
        last_px: f64::NAN,
    };
    for k in 0..TICKS {
        let stamp_ns = 1_000_000_000 + k * 1_000_000;
        let out = plant.sample(Stamp {
            seq: k + 1,
            stamp_ns,
        });
        if out.sensor.is_some() {
            held = out.sensor;
        }
        let cmd = *ctl.step(stamp_ns + 200_000, out.joint.as_ref(), held.as_ref());
        plant.step(Some(&cmd), DT);
        r.shaped_ticks += u64::from(ctl.telemetry.shaped);
        if ctl.fault() != 0 {
            assert_eq!(cmd.dq, [0.0; 7], "tick {k}: zero while faulted");
            prev = Some((cmd.dq, [0.0; 7]));
            continue;
        }
        let px = ctl.telemetry.error_px;
        if r.first_px.is_nan() {
            r.first_px = px;
        }
        r.last_px = px;
        let (last_dq, last_step) = prev.unwrap_or(([0.0; 7], [0.0; 7]));
        let mut step = [0.0; 7];
        for i in 0..7 {
            step[i] = cmd.dq[i] - last_dq[i];
            r.max_step = r.max_step.max(step[i].abs());
            r.max_step_change = r.max_step_change.max((step[i] - last_step[i]).abs());
        }
        prev = Some((cmd.dq, step));
    }
    r
}

#[test]
fn with_franka_limits_every_per_tick_velocity_step_stays_within_the_acceleration_and_jerk_limits() {
    let limits = ShapingLimits::franka(0.5);
    let (a, j) = (limits.acceleration[0], limits.jerk[0]);
    let raw = run(None);
    let shaped = run(Some(limits));
    println!(
        "hold-last 30 Hz / 40 ms, λ = 1: unshaped largest step {:.2e} rad/s; shaped {:.2e} \
         (A·dt = {:.2e}), step change {:.2e} (J·dt² = {:.2e}), {} shaped ticks, {:.1} → {:.2} px",
        raw.max_step,
        shaped.max_step,
        a * DT,
        shaped.max_step_change,
        j * DT * DT,
        shaped.shaped_ticks,
        shaped.first_px,
        shaped.last_px
    );
    assert!(
        raw.max_step > a * DT,
        "the unshaped staircase jumps beyond A·dt: {:.2e}",
        raw.max_step
    );
    assert_eq!(raw.shaped_ticks, 0, "no shaping, no flag");
    assert!(
        shaped.max_step <= a * DT + 1e-12,
        "step {:.3e} > A·dt = {:.3e}",
        shaped.max_step,
        a * DT
    );
    assert!(
        shaped.max_step_change <= j * DT * DT + 1e-12,
        "step change {:.3e} > J·dt² = {:.3e}",
        shaped.max_step_change,
        j * DT * DT
    );
    assert!(
        shaped.shaped_ticks > 0,
        "the telemetry flags the shaped ticks"
    );
    assert!(
        shaped.last_px < 0.2 * shaped.first_px,
        "the shaped loop still servoes: {:.1} → {:.2} px",
        shaped.first_px,
        shaped.last_px
    );
}
