//! Servoing at 1 kHz on a camera slower than the arm (issue 23,
//! `camera-rate`): the Viper s850 (built in) and the Franka Panda (its
//! URDF, `robots/panda`), schemes `classic` and `weighted`, 4-point IBVS.
//!
//! Camera cases: exact features every 1 ms tick; 60 Hz published 20 ms
//! after exposure; 30 Hz published 40 ms after (`sim_plant::frames`, the
//! emulation of `viper-sim --camera-rate-hz R --camera-latency-ms L`).
//! Modes, for the slow cameras:
//!
//! - `hold-last`: the last frame's features held and the task evaluated at
//!   the joint state of now, as if the frame had just been taken (the
//!   controller before issue 23; ViSP's one velocity per image). Done by
//!   handing servod the held frame with this tick's joint seq.
//! - `compensation`: L and J of the exposure instant from servod's joint
//!   history, features held (`feature_prediction = none`).
//! - `prediction`: s(t) ≈ s(t_exp) + L_s cVe eJe (q(t) − q(t_exp))
//!   between frames (`feature_prediction = joint`; Chaumette & Hutchinson
//!   2006, eq. 1 and 3).
//!
//! Every run is measured on the plant's true view of this instant (not on
//! servod's held or predicted one): time to converge (RMS error below
//! 0.5 px, then held for 1 s), overshoot (largest rise of the error above
//! its running minimum), final error, and the largest per-tick joint
//! velocity step |q̇_k − q̇_{k−1}|. A sweep over λ (classic, Viper) gives
//! the largest λ that converges for each camera case and mode.

use super::panda::{self, Mount, Start};
use super::setup::{ibvs_task, RunOptions};
use super::sweep::parallel_map;
use crate::figures::{save_into, Panel, Series};
use crate::report::{fmt, Comparison, Report, Table, Verdict};
use crate::sim::SimConfig;
use daemon::controller::{Controller, ControllerConfig};
use kinematics::Viper850;
use servo::prediction::FeaturePrediction;
use servo::shaping::ShapingLimits;
use shm_types::{SensorSample, MAX_JOINTS, MAX_POINTS};
use sim_plant::frames::FrameTiming;
use sim_plant::{Plant, Stamp};
use std::fmt::Write as _;

pub const CAMERA_RATE: &str = "camera-rate";

/// Convergence: RMS image error of the true view below this, px.
pub const CONVERGED_PX: f64 = 0.5;
/// … and staying below it this long, s.
pub const HOLD_S: f64 = 1.0;
/// Gain of the comparison runs, 1/s.
pub const LAMBDA: f64 = 1.0;
/// The gains of the stability sweep, 1/s (servod allows λ ≤ 20).
pub const SWEEP_LAMBDAS: [f64; 10] = [0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 20.0];
/// The quick sweep.
pub const QUICK_LAMBDAS: [f64; 2] = [1.0, 20.0];
/// A run whose error grows beyond this multiple of its start diverged.
pub const DIVERGED_FACTOR: f64 = 3.0;
/// Window of the velocity figure, s (after the start-up, before the end).
pub const WINDOW_S: (f64, f64) = (0.3, 0.6);
/// The schemes compared.
pub const SCHEMES: [&str; 2] = ["classic", "weighted"];

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arm {
    Viper,
    Panda,
}

impl Arm {
    pub fn name(self) -> &'static str {
        match self {
            Self::Viper => "viper",
            Self::Panda => "panda",
        }
    }
}

/// A camera: its rate and latency (None: exact features every tick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub name: &'static str,
    pub timing: Option<(f64, f64)>,
}

pub const EXACT: Camera = Camera {
    name: "exact 1 kHz",
    timing: None,
};
pub const CAM_60: Camera = Camera {
    name: "60 Hz / 20 ms",
    timing: Some((60.0, 20.0)),
};
pub const CAM_30: Camera = Camera {
    name: "30 Hz / 40 ms",
    timing: Some((30.0, 40.0)),
};
pub const CAMERAS: [Camera; 3] = [EXACT, CAM_60, CAM_30];

/// How servod fills the ticks between frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    HoldLast,
    Compensation,
    Prediction,
}

pub const MODES: [Mode; 3] = [Mode::HoldLast, Mode::Compensation, Mode::Prediction];

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Self::HoldLast => "hold-last",
            Self::Compensation => "compensation",
            Self::Prediction => "prediction",
        }
    }

    fn prediction(self) -> FeaturePrediction {
        match self {
            Self::Prediction => FeaturePrediction::Joint,
            _ => FeaturePrediction::None,
        }
    }
}

/// One run's set-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub arm: Arm,
    pub scheme: &'static str,
    pub camera: Camera,
    pub mode: Mode,
    pub lambda: f64,
}

impl Case {
    pub fn label(&self) -> String {
        if self.camera.timing.is_none() {
            self.camera.name.to_string()
        } else {
            format!("{}, {}", self.camera.name, self.mode.name())
        }
    }
}

/// What one run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    pub case: Case,
    pub converged: bool,
    pub diverged: bool,
    /// Start of the final stretch below `CONVERGED_PX`, s (NaN: never).
    pub t_conv_s: f64,
    pub initial_px: f64,
    /// Largest rise of the true error above its running minimum, px.
    pub overshoot_px: f64,
    pub final_px: f64,
    /// Largest |q̇_k − q̇_{k−1}| of one joint over fault-free ticks, rad/s.
    pub max_step: f64,
    /// When it happened, s.
    pub max_step_t_s: f64,
    /// Largest step on ticks without a new frame (between frames), rad/s.
    pub max_step_between: f64,
    /// Largest constraint weight of the run (weighted; 0: none active).
    pub max_weight: f64,
    /// Ticks with a fault after the first command (start-up excluded).
    pub fault_ticks: u64,
    /// (t, true RMS error px) every 10 ms.
    pub error_trace: Vec<(f64, f64)>,
    /// (t, q̇ of every joint) every tick inside `WINDOW_S`.
    pub dq_window: Vec<(f64, [f64; MAX_JOINTS])>,
}

/// The Panda's start: Franka's ready pose (every joint far from its
/// limits), the target 0.6 m ahead turned by 20° about the optical axis.
pub const PANDA_START: Start = Start {
    q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
    c_t_o_m: [0.03, -0.02, 0.6],
    c_thetau_o_rad: [0.05, -0.05, 0.35],
};

/// The plant and task of a case, as `SimConfig` (the Viper: the plant's
/// default start and target, the desired pose 0.5 m ahead).
fn sim_config(case: &Case, mount: &Mount) -> SimConfig {
    let mut cfg = match case.arm {
        Arm::Panda => panda::config(case.scheme, mount, &PANDA_START),
        Arm::Viper => {
            let mut cfg = SimConfig::new(case.scheme);
            if case.scheme == "weighted" {
                cfg = cfg.choice("gain", "constant").choice("progress", "off");
            }
            cfg.plant.fixed_camera.enabled = false;
            cfg.task = ibvs_task(Viper850::e_m_c_default(), panda::DEPTH_M);
            cfg
        }
    };
    cfg = cfg.param("lambda", case.lambda);
    cfg
}

/// servod's controller for the plant of `cfg`, as `Sim::new` builds it,
/// with the mode's feature prediction.
fn controller(cfg: &SimConfig, plant: &Plant, mode: Mode) -> anyhow::Result<Controller> {
    let robot = crate::sim::servod_robot(&cfg.plant)?;
    let ccfg = ControllerConfig {
        lockstep: true,
        period_ns: (plant.period_s() * 1e9).round() as u64,
        initial_scheme: cfg.scheme.clone(),
        blend_s: cfg.blend_s,
        prediction: mode.prediction(),
        ..ControllerConfig::default()
    };
    let mut ctl = Controller::new(ccfg, cfg.task.clone())?;
    ctl.set_robot(robot.code, robot.model);
    for (scheme, name, value) in &cfg.params {
        ctl.apply_param(scheme, name, value)
            .map_err(|e| anyhow::anyhow!("{scheme}.{name}: {e:?}"))?;
    }
    Ok(ctl)
}

/// RMS distance of the true view's points to the desired pixels, px.
fn true_error_px(view: &SensorSample, desired: &[[f64; 2]; MAX_POINTS]) -> f64 {
    let n = (view.n_points as usize).min(MAX_POINTS);
    if n == 0 {
        return f64::NAN;
    }
    let sq: f64 = view.points[..n]
        .iter()
        .zip(desired)
        .map(|(p, d)| (p.u_px - d[0]).powi(2) + (p.v_px - d[1]).powi(2))
        .sum();
    (sq / n as f64).sqrt()
}

/// Longest run, s: long enough for λ = 0.5 from the largest start error.
fn max_time_s(lambda: f64) -> f64 {
    4.0 + 10.0 / lambda
}

/// Per-run tracking of the measures.
struct Meter {
    below_since: Option<f64>,
    min_px: f64,
    prev_dq: Option<[f64; MAX_JOINTS]>,
    started: bool,
}

/// Runs one case in lockstep at 1 kHz.
pub fn run_case(case: Case, mount: &Mount) -> anyhow::Result<RunResult> {
    let cfg = sim_config(&case, mount);
    let mut plant = Plant::new(cfg.plant.clone()).map_err(|e| anyhow::anyhow!("plant: {e}"))?;
    plant.set_lockstep(true);
    if let Some((rate, latency)) = case.camera.timing {
        plant.set_frame_timing(Some(
            FrameTiming::new(rate, latency).map_err(|e| anyhow::anyhow!("{e}"))?,
        ));
    }
    let mut ctl = controller(&cfg, &plant, case.mode)?;
    let period_ns = (plant.period_s() * 1e9).round() as u64;
    let dt = plant.period_s();
    let max_ticks = (max_time_s(case.lambda) / dt).round() as u64;
    let mut r = RunResult {
        case,
        converged: false,
        diverged: false,
        t_conv_s: f64::NAN,
        initial_px: f64::NAN,
        overshoot_px: 0.0,
        final_px: f64::NAN,
        max_step: 0.0,
        max_step_t_s: f64::NAN,
        max_step_between: 0.0,
        max_weight: 0.0,
        fault_ticks: 0,
        error_trace: Vec::new(),
        dq_window: Vec::new(),
    };
    let mut m = Meter {
        below_since: None,
        min_px: f64::INFINITY,
        prev_dq: None,
        started: false,
    };
    let mut held: Option<SensorSample> = None;
    for seq in 1..=max_ticks {
        let stamp_ns = seq * period_ns;
        let out = plant.sample(Stamp { seq, stamp_ns });
        if out.sensor.is_some() {
            held = out.sensor;
        }
        let mut sensor = held;
        if let (Mode::HoldLast, Some(s), Some(j)) = (case.mode, sensor.as_mut(), out.joint) {
            // As if taken now: the task at this joint state, no history.
            s.joint_seq = j.seq;
        }
        let cmd = *ctl.step(stamp_ns, out.joint.as_ref(), sensor.as_ref());
        let faulted = ctl.fault() != 0;
        let desired = ctl.telemetry.desired_px;
        let w = &ctl.telemetry.weights
            [..(ctl.telemetry.n_weights as usize).min(ctl.telemetry.weights.len())];
        r.max_weight = w.iter().fold(r.max_weight, |a, x| a.max(*x));
        // A new frame changes the held features (exact features: every tick).
        let new_frame = out.sensor.is_some() && case.camera.timing.is_some();
        plant.step(Some(&cmd), dt);
        let t = plant.time_s();
        let px = true_error_px(&plant.sensor_sample(), &desired);
        if !measure_tick(&mut r, &mut m, (t, px), faulted, new_frame, &cmd.dq) {
            break;
        }
    }
    r.final_px = r.error_trace.last().map_or(f64::NAN, |e| e.1);
    if !r.converged {
        r.t_conv_s = f64::NAN;
    }
    Ok(r)
}

/// Updates the measures with one tick; false ends the run.
fn measure_tick(
    r: &mut RunResult,
    m: &mut Meter,
    (t, px): (f64, f64),
    faulted: bool,
    new_frame: bool,
    dq: &[f64; MAX_JOINTS],
) -> bool {
    let tick = (t * 1e3).round() as u64;
    if !m.started {
        if faulted {
            // Start-up: no frame has arrived yet, the arm waits.
            return true;
        }
        m.started = true;
        r.initial_px = px;
    } else if faulted {
        r.fault_ticks += 1;
    }
    if tick.is_multiple_of(10) {
        r.error_trace.push((t, px));
    }
    if t >= WINDOW_S.0 && t <= WINDOW_S.1 {
        r.dq_window.push((t, *dq));
    }
    if !faulted {
        if let Some(prev) = m.prev_dq {
            let step = dq
                .iter()
                .zip(&prev)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            if step > r.max_step {
                r.max_step = step;
                r.max_step_t_s = t;
            }
            if !new_frame {
                r.max_step_between = r.max_step_between.max(step);
            }
        }
        m.prev_dq = Some(*dq);
    } else {
        m.prev_dq = None;
    }
    m.min_px = m.min_px.min(px);
    r.overshoot_px = r.overshoot_px.max(px - m.min_px);
    if !px.is_finite() || px > DIVERGED_FACTOR * r.initial_px {
        r.diverged = true;
        r.error_trace.push((t, px));
        return false;
    }
    if px < CONVERGED_PX && !faulted {
        let since = *m.below_since.get_or_insert(t);
        if t - since >= HOLD_S {
            r.converged = true;
            r.t_conv_s = since;
            r.error_trace.push((t, px));
            return false;
        }
    } else {
        m.below_since = None;
    }
    true
}

/// Every run of the experiment.
#[derive(Debug, Clone)]
pub struct CameraRateRuns {
    /// The comparison runs at `LAMBDA`.
    pub runs: Vec<RunResult>,
    /// The λ sweep (classic, Viper).
    pub sweep: Vec<RunResult>,
}

impl CameraRateRuns {
    /// The comparison run of a case at `LAMBDA` (exact: any mode).
    pub fn get(&self, arm: Arm, scheme: &str, camera: Camera, mode: Mode) -> Option<&RunResult> {
        self.runs.iter().find(|r| {
            r.case.arm == arm
                && r.case.scheme == scheme
                && r.case.camera == camera
                && (camera.timing.is_none() || r.case.mode == mode)
        })
    }

    /// The sweep's run of an arm, camera, mode and λ.
    pub fn sweep_run(
        &self,
        arm: Arm,
        camera: Camera,
        mode: Mode,
        lambda: f64,
    ) -> Option<&RunResult> {
        self.sweep.iter().find(|r| {
            r.case.arm == arm
                && r.case.camera == camera
                && (camera.timing.is_none() || r.case.mode == mode)
                && r.case.lambda == lambda
        })
    }

    /// Largest λ of the sweep that converged, for a camera and mode, with
    /// every smaller λ converged too (NaN: none).
    pub fn largest_stable_lambda(&self, arm: Arm, camera: Camera, mode: Mode) -> f64 {
        let mut best = f64::NAN;
        let mut runs: Vec<&RunResult> = self
            .sweep
            .iter()
            .filter(|r| {
                r.case.arm == arm
                    && r.case.camera == camera
                    && (camera.timing.is_none() || r.case.mode == mode)
            })
            .collect();
        runs.sort_by(|a, b| a.case.lambda.total_cmp(&b.case.lambda));
        for r in runs {
            if !r.converged {
                break;
            }
            best = r.case.lambda;
        }
        best
    }
}

/// The cases of a (robot, scheme): the exact camera once, each slow
/// camera in every mode.
fn cases_of(
    arm: Arm,
    scheme: &'static str,
    lambda: f64,
    cameras: &[Camera],
    modes: &[Mode],
) -> Vec<Case> {
    let mut out = Vec::new();
    for &camera in cameras {
        let ms: &[Mode] = if camera.timing.is_none() {
            &[Mode::Prediction]
        } else {
            modes
        };
        for &mode in ms {
            out.push(Case {
                arm,
                scheme,
                camera,
                mode,
                lambda,
            });
        }
    }
    out
}

/// Runs the experiment (the quick form: the Viper, classic, exact and
/// 30 Hz / 40 ms hold-last and prediction, λ ∈ {1, 20}).
pub fn camera_rate(quick: bool, threads: usize, progress: bool) -> anyhow::Result<CameraRateRuns> {
    let mount = panda::mount()?;
    let (cases, sweep_cases) = if quick {
        let cams = [EXACT, CAM_30];
        let modes = [Mode::HoldLast, Mode::Prediction];
        let cases = cases_of(Arm::Viper, "classic", LAMBDA, &cams, &modes);
        let sweep: Vec<Case> = QUICK_LAMBDAS
            .iter()
            .filter(|&&l| l != LAMBDA)
            .flat_map(|&l| cases_of(Arm::Viper, "classic", l, &cams, &modes))
            .collect();
        (cases, sweep)
    } else {
        let mut cases = Vec::new();
        for arm in [Arm::Viper, Arm::Panda] {
            for scheme in SCHEMES {
                cases.extend(cases_of(arm, scheme, LAMBDA, &CAMERAS, &MODES));
            }
        }
        let sweep: Vec<Case> = SWEEP_LAMBDAS
            .iter()
            .filter(|&&l| l != LAMBDA)
            .flat_map(|&l| {
                [Arm::Viper, Arm::Panda]
                    .into_iter()
                    .flat_map(move |arm| cases_of(arm, "classic", l, &CAMERAS, &MODES))
            })
            .collect();
        (cases, sweep)
    };
    let all: Vec<Case> = cases.iter().chain(&sweep_cases).copied().collect();
    let results = parallel_map(&all, threads, progress, CAMERA_RATE, |c| {
        run_case(*c, &mount)
    })
    .into_iter()
    .collect::<anyhow::Result<Vec<_>>>()?;
    let (runs, mut sweep): (Vec<_>, Vec<_>) =
        results.into_iter().partition(|r| cases.contains(&r.case));
    // The sweep includes the comparison runs of classic at LAMBDA.
    sweep.extend(runs.iter().filter(|r| r.case.scheme == "classic").cloned());
    Ok(CameraRateRuns { runs, sweep })
}

/// The scenario: runs, CSVs, comparisons, figures.
pub fn camera_rate_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = camera_rate(opts.quick, opts.threads, opts.progress)?;
    setup_lines(r, opts.quick);
    r.write_csv(&opts.out_dir, "runs.csv", &summary_table(&runs.runs))?;
    r.write_csv(&opts.out_dir, "sweep.csv", &summary_table(&runs.sweep))?;
    std::fs::write(opts.out_dir.join("runs_named.csv"), named_csv(&runs))?;
    r.csv.push("runs_named.csv".into());
    compare(r, &runs);
    observations(r, &runs);
    r.notes.push(results_table(&runs));
    r.notes.push(sweep_table(&runs));
    figures(r, opts, &runs)
}

fn setup_lines(r: &mut Report, quick: bool) {
    r.setup.push(format!(
        "In-process lockstep at 1 kHz: sim_plant's Viper s850 (default start and target, desired pose {} m ahead) and the Panda of robots/panda (ready pose, target 0.6 m ahead turned 20° about the optical axis); servod's Controller, 4-point IBVS, λ = {LAMBDA}",
        panda::DEPTH_M
    ));
    r.setup.push("Cameras: exact features every tick; 60 Hz published 20 ms after exposure; 30 Hz published 40 ms after (sim_plant::frames, as viper-sim --camera-rate-hz/--camera-latency-ms), the last frame held between publications".into());
    r.setup.push("Modes: hold-last (the held frame treated as taken now: task at the current q, the controller before issue 23), compensation (L, J at the exposure's q from servod's joint history, feature_prediction = none), prediction (feature_prediction = joint: s += L cVe eJe Δq)".into());
    r.setup.push(format!(
        "Measured on the plant's true view: converged = RMS error < {CONVERGED_PX} px held {HOLD_S} s (time = start of that stretch, from t = 0, start-up latency included); overshoot = largest rise of the error above its running minimum; step = largest per-tick |q̇_k − q̇_(k−1)| of one joint over consecutive fault-free ticks; diverged = error > {DIVERGED_FACTOR}× its start"
    ));
    let lambdas: Vec<String> = if quick {
        QUICK_LAMBDAS.iter().map(|l| l.to_string()).collect()
    } else {
        SWEEP_LAMBDAS.iter().map(|l| l.to_string()).collect()
    };
    r.setup.push(format!(
        "Stability sweep (classic; the Viper and the Panda, the Viper only when quick): λ ∈ {{{}}}; largest stable λ = the largest λ converging with every smaller one converging too",
        lambdas.join(", ")
    ));
    if quick {
        r.setup.push(
            "Quick form: Viper, classic, exact and 30 Hz / 40 ms (hold-last, prediction) only"
                .into(),
        );
    }
}

/// What the tables show beyond the comparison rows.
fn observations(r: &mut Report, runs: &CameraRateRuns) {
    let weight = runs
        .runs
        .iter()
        .filter(|x| x.case.scheme == "weighted")
        .fold(0.0f64, |a, x| a.max(x.max_weight));
    if runs.runs.iter().any(|x| x.case.scheme == "weighted") {
        r.notes.push(format!(
            "weighted: from these starts no joint enters its activation band (largest weight {}), so it runs as classic does; a start near a limit (panda-joint-limits) would tell them apart",
            fmt(weight, 2)
        ));
    }
    if let (Some(e), Some(h)) = (
        runs.get(Arm::Viper, "classic", EXACT, Mode::Prediction),
        runs.get(Arm::Viper, "classic", CAM_30, Mode::HoldLast),
    ) {
        r.notes.push(format!(
            "At λ = 1, hold-last converges sooner than the exact case ({} s vs {} s, Viper classic, 30 Hz / 40 ms): it acts on an older, larger error, a higher effective gain; at large λ the same lag makes it oscillate (the sweep table, error.png)",
            fmt(h.t_conv_s, 2),
            fmt(e.t_conv_s, 2)
        ));
    }
}

/// One row per run: codes (arm 0 viper 1 panda; scheme 0 classic 1
/// weighted; camera 0 exact 1 60 Hz 2 30 Hz; mode 0 hold-last 1
/// compensation 2 prediction) and the measures.
fn summary_table(runs: &[RunResult]) -> Table {
    let mut t = Table::new(&[
        "arm",
        "scheme",
        "camera",
        "mode",
        "lambda",
        "converged",
        "diverged",
        "t_conv_s",
        "initial_px",
        "overshoot_px",
        "final_px",
        "max_step_rad_s",
        "fault_ticks",
    ]);
    for r in runs {
        let c = &r.case;
        t.push(vec![
            (c.arm == Arm::Panda) as u8 as f64,
            SCHEMES.iter().position(|s| *s == c.scheme).unwrap_or(0) as f64,
            CAMERAS.iter().position(|x| *x == c.camera).unwrap_or(0) as f64,
            MODES.iter().position(|x| *x == c.mode).unwrap_or(0) as f64,
            c.lambda,
            r.converged as u8 as f64,
            r.diverged as u8 as f64,
            r.t_conv_s,
            r.initial_px,
            r.overshoot_px,
            r.final_px,
            r.max_step,
            r.fault_ticks as f64,
        ]);
    }
    t
}

/// The same rows with names (comparison runs and sweep).
fn named_csv(runs: &CameraRateRuns) -> String {
    let mut s = String::from("set,arm,scheme,camera,mode,lambda,converged,t_conv_s,overshoot_px,final_px,max_step_rad_s,max_step_between_rad_s,max_weight\n");
    for (set, list) in [("runs", &runs.runs), ("sweep", &runs.sweep)] {
        for r in list.iter() {
            let c = &r.case;
            let mode = if c.camera.timing.is_none() {
                "exact"
            } else {
                c.mode.name()
            };
            let _ = writeln!(
                s,
                "{set},{},{},{},{mode},{},{},{},{},{},{},{},{}",
                c.arm.name(),
                c.scheme,
                c.camera.name,
                c.lambda,
                r.converged,
                r.t_conv_s,
                r.overshoot_px,
                r.final_px,
                r.max_step,
                r.max_step_between,
                r.max_weight
            );
        }
    }
    s
}

/// Markdown table of the comparison runs.
fn results_table(runs: &CameraRateRuns) -> String {
    let mut s = String::from(
        "Runs at λ = 1 (true error):\n\n| arm | scheme | camera, mode | converged | t_conv (s) | overshoot (px) | final (px) | largest step (rad/s) | between frames (rad/s) | largest weight |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &runs.runs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {:.2e} | {:.2e} | {} |",
            r.case.arm.name(),
            r.case.scheme,
            r.case.label(),
            if r.converged {
                "yes"
            } else if r.diverged {
                "diverged"
            } else {
                "no"
            },
            fmt(r.t_conv_s, 2),
            fmt(r.overshoot_px, 2),
            fmt(r.final_px, 3),
            r.max_step,
            r.max_step_between,
            fmt(r.max_weight, 2)
        );
    }
    s
}

/// Markdown tables of the sweep of each arm: largest stable λ, and at
/// each λ the time to converge and the overshoot per camera and mode.
fn sweep_table(runs: &CameraRateRuns) -> String {
    let mut s = String::new();
    for arm in [Arm::Viper, Arm::Panda] {
        if runs.sweep.iter().any(|x| x.case.arm == arm) {
            arm_sweep_table(&mut s, runs, arm);
        }
    }
    s
}

fn arm_sweep_table(s: &mut String, runs: &CameraRateRuns, arm: Arm) {
    let _ = write!(s, "Largest stable λ ({}, classic):\n\n| camera | hold-last | compensation | prediction |\n|---|---|---|---|\n", arm.name());
    for camera in CAMERAS {
        let cell = |m| stable_text(runs, arm, camera, m);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            camera.name,
            cell(Mode::HoldLast),
            cell(Mode::Compensation),
            cell(Mode::Prediction)
        );
    }
    let mut lambdas: Vec<f64> = runs.sweep.iter().map(|x| x.case.lambda).collect();
    lambdas.sort_by(f64::total_cmp);
    lambdas.dedup();
    let _ = write!(
        s,
        "\n{} sweep, time to converge (s) / overshoot (px):\n\n| λ | exact |",
        arm.name()
    );
    let slow = [CAM_60, CAM_30];
    for c in slow {
        for m in MODES {
            let _ = write!(s, " {} {} |", c.name, m.name());
        }
    }
    s.push_str("\n|---|---|");
    s.push_str(&"---|".repeat(slow.len() * MODES.len()));
    s.push('\n');
    let cell = |x: Option<&RunResult>| {
        x.map_or("—".into(), |x| {
            format!("{} / {}", fmt(x.t_conv_s, 2), fmt(x.overshoot_px, 2))
        })
    };
    for l in lambdas {
        let _ = write!(
            s,
            "| {l} | {} |",
            cell(runs.sweep_run(arm, EXACT, Mode::Prediction, l))
        );
        for c in slow {
            for m in MODES {
                let _ = write!(s, " {} |", cell(runs.sweep_run(arm, c, m, l)));
            }
        }
        s.push('\n');
    }
    s.push('\n');
}

/// The paper-vs-measured rows: the target and the literature's claims.
fn compare(r: &mut Report, runs: &CameraRateRuns) {
    target_rows(r, runs);
    corke_row(r, runs);
    dlr_row(r, runs);
    visp_row(r, runs);
}

/// Largest λ of the sweep.
fn top_lambda(runs: &CameraRateRuns) -> f64 {
    runs.sweep.iter().fold(0.0f64, |m, x| m.max(x.case.lambda))
}

/// "≥ λ" when the largest λ of the sweep converged, else the λ.
fn stable_text(runs: &CameraRateRuns, arm: Arm, camera: Camera, mode: Mode) -> String {
    let l = runs.largest_stable_lambda(arm, camera, mode);
    if l >= top_lambda(runs) {
        format!("≥ {}", fmt(l, 0))
    } else {
        fmt(l, 1)
    }
}

/// Corke & Good 1996: feed-forward over a velocity loop is robust.
fn corke_row(r: &mut Report, runs: &CameraRateRuns) {
    let top = top_lambda(runs);
    for arm in [Arm::Viper, Arm::Panda] {
        let os = |m| {
            runs.sweep_run(arm, CAM_30, m, top)
                .map_or(f64::NAN, |x| x.overshoot_px)
        };
        let (hold, comp, pred) = (
            os(Mode::HoldLast),
            os(Mode::Compensation),
            os(Mode::Prediction),
        );
        if !pred.is_finite() {
            continue;
        }
        let stable = |m| runs.largest_stable_lambda(arm, CAM_30, m);
        let no_less = stable(Mode::Prediction) >= stable(Mode::HoldLast);
        r.compare(Comparison::new(
            format!("Corke & Good 1996: feed-forward over a velocity loop is robust ({} classic, 30 Hz / 40 ms: largest stable λ; overshoot at the largest λ)", arm.name()),
            "feed-forward robust, no tuning to the delay",
            format!(
                "largest stable λ: prediction {}, compensation {}, hold-last {}; overshoot at λ = {}: prediction {} px, compensation {} px, hold-last {} px",
                stable_text(runs, arm, CAM_30, Mode::Prediction),
                stable_text(runs, arm, CAM_30, Mode::Compensation),
                stable_text(runs, arm, CAM_30, Mode::HoldLast),
                fmt(top, 0),
                fmt(pred, 2),
                fmt(comp, 2),
                fmt(hold, 2)
            ),
            Verdict::graded(no_less && pred < 0.1 * hold, no_less && pred <= hold),
            "servod caps λ at 20; where no mode diverges below it (the joint-speed limits bound the command on large errors) robustness shows as overshoot: the prediction is a feed-forward of the arm's own motion since the exposure, holding the frame overshoots more as λ grows; the Smith-predictor half of the claim is not tested",
        ));
    }
}

/// The target: at 30 Hz / 40 ms with prediction, convergence time
/// within 20 % of the exact 1 kHz case, per arm and scheme.
fn target_rows(r: &mut Report, runs: &CameraRateRuns) {
    for arm in [Arm::Viper, Arm::Panda] {
        for scheme in SCHEMES {
            let (Some(e), Some(p)) = (
                runs.get(arm, scheme, EXACT, Mode::Prediction),
                runs.get(arm, scheme, CAM_30, Mode::Prediction),
            ) else {
                continue;
            };
            let ratio = p.t_conv_s / e.t_conv_s;
            let holds = p.converged && e.converged && ratio <= 1.2;
            r.compare(Comparison::new(
                format!(
                    "target: {} {scheme}, 30 Hz / 40 ms with prediction vs exact, time to converge",
                    arm.name()
                ),
                "within 20 % (issue 23)",
                format!(
                    "{} s vs {} s ({}×)",
                    fmt(p.t_conv_s, 2),
                    fmt(e.t_conv_s, 2),
                    fmt(ratio, 2)
                ),
                Verdict::graded(holds, p.converged),
                if holds {
                    ""
                } else {
                    "the prediction converges but later than the target"
                },
            ));
        }
    }
}

/// DLR: accurate as long as the exposure instant is known.
fn dlr_row(r: &mut Report, runs: &CameraRateRuns) {
    let slow: Vec<&RunResult> = runs
        .runs
        .iter()
        .filter(|x| x.case.camera.timing.is_some() && x.case.mode != Mode::HoldLast)
        .collect();
    let worst = slow.iter().fold(0.0f64, |m, x| m.max(x.final_px));
    let all = slow.iter().all(|x| x.converged);
    let hold_ok = runs
        .runs
        .iter()
        .filter(|x| x.case.camera.timing.is_some() && x.case.mode == Mode::HoldLast)
        .all(|x| x.converged);
    r.compare(Comparison::new(
        "DLR (asynchronous vision and control): accurate if the exposure instant is known",
        "accurate",
        format!("compensation and prediction: {} of {} runs converge, worst final error {} px", slow.iter().filter(|x| x.converged).count(), slow.len(), fmt(worst, 3)),
        Verdict::reproduced_if(all && worst < CONVERGED_PX),
        if hold_ok {
            "for a static target hold-last ends accurate too (the steady state needs no timing); the claim's tracking case is not tested here"
        } else {
            "hold-last, which dates the frame wrongly, fails some runs"
        },
    ));
}

/// ViSP: one velocity per image.
fn visp_row(r: &mut Report, runs: &CameraRateRuns) {
    let a_dt = ShapingLimits::franka(1.0).acceleration[0] * 1e-3;
    let step = |arm, m| {
        runs.runs
            .iter()
            .filter(|x| x.case.arm == arm && x.case.camera == CAM_30 && x.case.mode == m)
            .fold(0.0f64, |a, x| a.max(x.max_step))
    };
    let converged = runs
        .runs
        .iter()
        .filter(|x| x.case.mode != Mode::Prediction && x.case.camera.timing.is_some())
        .all(|x| x.converged);
    let mut measured =
        format!("hold-last and compensation converge in every run: {converged}; largest step");
    for arm in [Arm::Viper, Arm::Panda] {
        let _ = write!(
            measured,
            " — {}: hold-last {:.2e}, compensation {:.2e}, prediction {:.2e} rad/s",
            arm.name(),
            step(arm, Mode::HoldLast),
            step(arm, Mode::Compensation),
            step(arm, Mode::Prediction)
        );
    }
    let _ = write!(measured, "; Franka's A·dt = {a_dt:.2e} rad/s");
    let (hold, pred) = (
        step(Arm::Panda, Mode::HoldLast),
        step(Arm::Panda, Mode::Prediction),
    );
    r.compare(Comparison::new(
        "ViSP: one velocity per image, the robot's loop holds it (the features held: hold-last, and compensation, whose command is constant between frames as ViSP's; 30 Hz / 40 ms, λ = 1, largest per-tick step over the runs)",
        "works; the command is a staircase",
        measured,
        Verdict::graded(converged && hold > a_dt, converged),
        format!(
            "holding the features converges, with a jump at each frame (between frames the slow-camera modes change by < 1e-3 rad/s per tick, compensation not at all); on the Panda (a Franka) both held modes jump beyond A·dt and prediction ({pred:.2e}) stays below it; compensation (L, J and features all held) jumps most; prediction's remaining jump is, by inference (no run isolates it), L and J moving from one exposure instant to the next, as they are held between frames"
        ),
    ));
}

/// Error against time for the slow cameras, and the joint velocity
/// in a short window (Viper, classic).
fn figures(r: &mut Report, opts: &RunOptions, runs: &CameraRateRuns) -> anyhow::Result<()> {
    let exact = runs.get(Arm::Viper, "classic", EXACT, Mode::Prediction);
    let mut error_panels = Vec::new();
    let mut dq_panels = Vec::new();
    let mut step_panels = Vec::new();
    for camera in [CAM_60, CAM_30] {
        let mut p = Panel::new(
            &format!("Viper classic, {}, λ = {LAMBDA}", camera.name),
            "t (s)",
            "log10 error (px)",
        )
        .hline(CONVERGED_PX.log10());
        let hold = runs.get(Arm::Viper, "classic", camera, Mode::HoldLast);
        let joint = hold.map_or(0, steppiest_joint);
        let mut d = Panel::new(
            &format!("{}: q̇{} (1 kHz)", camera.name, joint + 1),
            "t (s)",
            "rad/s",
        );
        let mut st = Panel::new(
            &format!("{}: largest |Δq̇| per tick", camera.name),
            "t (s)",
            "log10 rad/s",
        );
        if let Some(e) = exact {
            p = p.with(log_error_series("exact 1 kHz", e).dashed().color(6));
            d = d.with(dq_series("exact 1 kHz", e, joint).dashed().color(6));
            st = st.with(step_series("exact 1 kHz", e).dashed().color(6));
        }
        for (k, mode) in MODES.iter().enumerate() {
            if let Some(x) = runs.get(Arm::Viper, "classic", camera, *mode) {
                p = p.with(log_error_series(mode.name(), x).color(k));
                d = d.with(dq_series(mode.name(), x, joint).color(k));
                st = st.with(step_series(mode.name(), x).color(k));
            }
        }
        // At λ = 1 the two cameras look alike: the 30 Hz one only.
        if p.series.len() > 1 && camera == CAM_30 {
            error_panels.push(p);
        }
        if d.series.len() > 1 {
            dq_panels.push(d);
            step_panels.push(st);
        }
    }
    let top = top_lambda(runs);
    for camera in [CAM_60, CAM_30] {
        let mut p = Panel::new(
            &format!("Viper classic, {}, λ = {}", camera.name, fmt(top, 0)),
            "t (s)",
            "log10 error (px)",
        )
        .hline(CONVERGED_PX.log10());
        if let Some(e) = runs.sweep_run(Arm::Viper, EXACT, Mode::Prediction, top) {
            p = p.with(log_error_series("exact 1 kHz", e).dashed().color(6));
        }
        for (k, mode) in MODES.iter().enumerate() {
            if let Some(x) = runs.sweep_run(Arm::Viper, camera, *mode, top) {
                p = p.with(log_error_series(mode.name(), x).color(k));
            }
        }
        if p.series.len() > 1 {
            error_panels.push(p);
        }
    }
    save_into(r, &opts.out_dir, "error.png", "True RMS image error (log10 px) against time, Viper classic: 30 Hz / 40 ms at λ = 1, then both cameras at the sweep's largest λ (hold-last and compensation oscillate, prediction does not); exact features dashed; dotted: 0.5 px", &error_panels, 3)?;
    dq_panels.extend(step_panels);
    save_into(r, &opts.out_dir, "velocity.png", "Viper classic λ = 1, 0.3–0.6 s at 1 kHz: top, the commanded velocity of the joint with hold-last's largest step; bottom, the largest per-tick |q̇_k − q̇_(k−1)| over the joints (log10; exact dashed)", &dq_panels, 2)
}

fn log_error_series(label: &str, x: &RunResult) -> Series {
    let (t, e): (Vec<f64>, Vec<f64>) = x
        .error_trace
        .iter()
        .map(|(t, e)| (*t, e.max(1e-3).log10()))
        .unzip();
    Series::new(label, t, e)
}

/// The joint whose command steps most in the figure's window.
fn steppiest_joint(x: &RunResult) -> usize {
    let mut best = (0, 0.0f64);
    for w in x.dq_window.windows(2) {
        for i in 0..MAX_JOINTS {
            let d = (w[1].1[i] - w[0].1[i]).abs();
            if d > best.1 {
                best = (i, d);
            }
        }
    }
    best.0
}

fn dq_series(label: &str, x: &RunResult, joint: usize) -> Series {
    let (t, v): (Vec<f64>, Vec<f64>) = x.dq_window.iter().map(|(t, dq)| (*t, dq[joint])).unzip();
    Series::new(label, t, v)
}

/// log10 of the largest per-joint step of each tick in the window.
fn step_series(label: &str, x: &RunResult) -> Series {
    let (t, v): (Vec<f64>, Vec<f64>) = x
        .dq_window
        .windows(2)
        .map(|w| {
            let step = w[1]
                .1
                .iter()
                .zip(&w[0].1)
                .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
            (w[1].0, step.max(1e-7).log10())
        })
        .unzip();
    Series::new(label, t, v)
}
