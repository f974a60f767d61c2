//! The controller: one tick from (joint sample, sensor sample) to a joint
//! velocity command and a telemetry record, plus the handling of client
//! requests at tick boundaries. No I/O and no clock: the loop (`rt`), the
//! tests and the offline replay drive it alike, so a run is reproducible.

use crate::plausible::Plausibility;
use crate::wire_task::WireTask;
use core::fmt::Write;
use servo::history::JointHistory;
use servo::prediction::FeaturePrediction;
use servo::registry::Registry;
use servo::shaping::{Shaper, ShapingLimits};
use servo::task::{TaskBuilder, TaskConfig, MAX_CONSTRAINTS, MAX_TASK};
use servo::{norm, ControlLaw, Dims, LawError, TickReport, MAX_DOF};
use shm_types::{
    fault, ControlRequest, ControlResponse, FixedText, JointState, JointVelocityCommand,
    MalformedSample, ParamInfo, PlantState, RequestCode, ResponseCode, RobotCode, SensorSample,
    StatusSnapshot, Telemetry, MAX_WEIGHTS,
};

/// Loop-level settings the controller needs.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// Control period, ns.
    pub period_ns: u64,
    /// Samples older than this are stale, ns. In lockstep, where samples
    /// carry simulated time, it is the wall-time grace before a joint sample
    /// without its camera sample is answered with zero velocity. A camera
    /// sample that states its frame period is dated by `stale_frames`.
    pub max_sample_age_ns: u64,
    /// A camera sample with a frame period T is stale once it has been the
    /// newest for more than `stale_frames` · T (K missed frames).
    pub stale_frames: u32,
    /// How the ticks between two camera frames are filled.
    pub prediction: FeaturePrediction,
    /// Per-joint acceleration and jerk limits on the law's q̇, applied
    /// before the blend (`None`: the law's output as it is).
    pub shaping: Option<ShapingLimits>,
    /// Blend time of a scheme switch and of the ramp after a fault, s.
    pub blend_s: f64,
    /// Lockstep: no wall-clock staleness, time from the plant's sim time.
    pub lockstep: bool,
    /// Scheme active at start.
    pub initial_scheme: String,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            period_ns: 1_000_000,
            max_sample_age_ns: 20_000_000,
            stale_frames: DEFAULT_STALE_FRAMES,
            prediction: FeaturePrediction::Joint,
            shaping: None,
            blend_s: 0.1,
            lockstep: false,
            initial_scheme: "hold".into(),
        }
    }
}

/// Missed frames after which a camera sample is stale (`--stale-frames`).
pub const DEFAULT_STALE_FRAMES: u32 = 3;

/// The camera sample held, and when servod first saw it (the staleness
/// clock: wall time, or simulated time in lockstep), ns.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct SensorArrival {
    id: (u64, u64),
    first_seen_ns: u64,
}

/// Counters kept across ticks (read by status and telemetry).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counters {
    pub ticks: u64,
    pub fault_ticks: u64,
    pub rejected_samples: u64,
    pub missed_deadlines: u64,
    pub worst_compute_ns: u64,
    /// Ticks whose command was scaled down to the joint speed limits.
    pub saturated_ticks: u64,
    /// Ticks whose command the acceleration / jerk limits changed.
    pub shaped_ticks: u64,
}

/// The daemon's state machine around the control laws.
pub struct Controller {
    pub config: ControllerConfig,
    registry: Registry,
    active: usize,
    task: WireTask,
    /// Command at the start of the current blend, and its start tick.
    blend_from: [f64; MAX_DOF],
    blend_start: u64,
    blend_from_name: FixedText<16>,
    /// The law's raw output and the blended command of the last tick.
    dq_law: [f64; MAX_DOF],
    pub command: JointVelocityCommand,
    pub telemetry: Telemetry,
    report: TickReport,
    pub counters: Counters,
    fault: u32,
    /// Fault bits the loop adds from outside the tick (recording failures).
    pub external_fault: u32,
    /// Fault bits of the samples' sources, set by the loop before each tick
    /// (`second-plant`): they stop the arm like a bad sample.
    pub source_fault: u32,
    /// (seq, stamp) of the last refused joint / sensor sample, so that a
    /// sample held over several ticks is counted once in `rejected_samples`.
    rejected_joint: Option<Refusal>,
    rejected_sensor: Option<Refusal>,
    plausible: Plausibility,
    /// The joint samples of the last 512 ms, to pair a camera frame with
    /// the joint state of its exposure.
    history: JointHistory,
    sensor_arrival: Option<SensorArrival>,
    /// q at the exposure of this tick's camera sample.
    q_exposure: [f64; MAX_DOF],
    /// The acceleration / jerk limiter of the law's output, when configured.
    shaper: Option<Shaper>,
    /// Whether the shaper changed this tick's command.
    shaped: bool,
    /// This tick's `plant-watchdog` / `foreign-command` bits.
    plant_fault: u32,
    tick: u64,
    /// Real-time options (bit 0 SCHED_FIFO, 1 mlockall, 2 affinity).
    pub rt_requested: u32,
    pub rt_granted: u32,
    pub start_ns: u64,
    pub last_now_ns: u64,
    /// Timing mode and counters, kept by the loop (`rt`).
    pub timing: crate::rt::timing::TimingStatus,
}

/// Sizes every law is built for.
pub const DIMS: Dims = servo::task::TASK_DIMS;

/// Why the controller could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error("unknown scheme {name:?} (--scheme); available: {available}")]
    UnknownScheme { name: String, available: String },
}

impl Controller {
    pub fn new(config: ControllerConfig, task: TaskConfig) -> Result<Self, ControllerError> {
        let registry = Registry::new(DIMS);
        let active = registry.index_of(&config.initial_scheme).ok_or_else(|| {
            ControllerError::UnknownScheme {
                name: config.initial_scheme.clone(),
                available: registry.names_joined(),
            }
        })?;
        let shaper = config.shaping.map(Shaper::new);
        let telemetry = Telemetry {
            scheme: FixedText::new(registry.get(active).name()),
            ..Telemetry::default()
        };
        Ok(Self {
            config,
            registry,
            active,
            task: WireTask::new(task),
            blend_from: [0.0; MAX_DOF],
            blend_start: 0,
            blend_from_name: FixedText::default(),
            dq_law: [0.0; MAX_DOF],
            command: JointVelocityCommand::default(),
            telemetry,
            report: TickReport::empty(),
            counters: Counters::default(),
            fault: fault::JOINT_STALE | fault::SENSOR_STALE,
            external_fault: 0,
            source_fault: 0,
            rejected_joint: None,
            rejected_sensor: None,
            plausible: Plausibility::default(),
            history: JointHistory::new(),
            sensor_arrival: None,
            q_exposure: [0.0; MAX_DOF],
            shaper,
            shaped: false,
            plant_fault: 0,
            tick: 0,
            rt_requested: 0,
            rt_granted: 0,
            start_ns: 0,
            last_now_ns: 0,
            timing: Default::default(),
        })
    }

    /// Runs every law once on a synthetic input so per-thread buffers
    /// (faer's matmul arena) are allocated now, on the calling thread.
    pub fn warm_up(&mut self) {
        servo::linalg::Svd::new(MAX_TASK + MAX_CONSTRAINTS, MAX_DOF).warm_up();
    }

    pub fn scheme(&self) -> &'static str {
        self.registry.get(self.active).name()
    }

    pub fn fault(&self) -> u32 {
        self.fault
    }

    pub fn tick_index(&self) -> u64 {
        self.tick
    }

    /// Servo the configured robot only (see `TaskBuilder::set_robot`).
    pub fn set_robot(&mut self, code: RobotCode, robot: Box<dyn kinematics::Robot>) {
        self.task.set_robot(code, robot);
    }

    pub fn builder(&self) -> &TaskBuilder {
        &self.task.builder
    }

    /// One control tick. `now_ns` is the monotonic time of the tick (used
    /// only for staleness in real-time mode); `joint`/`sensor` are the latest
    /// samples, if any. Fills `self.command` and `self.telemetry`.
    pub fn step(
        &mut self,
        now_ns: u64,
        joint: Option<&JointState>,
        sensor: Option<&SensorSample>,
    ) -> &JointVelocityCommand {
        self.last_now_ns = now_ns;
        let mut dq = [0.0; MAX_DOF];
        let fault = match self.check_samples(now_ns, joint, sensor) {
            // The plant's own faults (watchdog, another commander) stop
            // the arm but do not hide what the law would report.
            Ok((j, s)) => self.compute(j, s) | self.plant_fault,
            Err(bits) => bits,
        };
        self.shaped = false;
        if fault == 0 {
            self.shape();
            self.blend(&mut dq);
            if saturate(&mut dq, self.task.builder.dq_max()) {
                self.counters.saturated_ticks += 1;
            }
        } else {
            self.enter_fault();
        }
        self.fault = fault;
        self.counters.ticks += 1;
        if fault != 0 {
            self.counters.fault_ticks += 1;
        }
        self.fill_command(&dq, joint, sensor);
        self.fill_telemetry(&dq);
        self.tick += 1;
        &self.command
    }

    /// Validates and dates the samples; returns fault bits when unusable.
    fn check_samples<'a>(
        &mut self,
        now_ns: u64,
        joint: Option<&'a JointState>,
        sensor: Option<&'a SensorSample>,
    ) -> Result<(&'a JointState, &'a SensorSample), u32> {
        let (Some(j), Some(s)) = (joint, sensor) else {
            if let Some(j) = joint {
                // Joint samples before the first camera frame are history
                // that frame, exposed earlier, is paired with (never one
                // refused before: a refusal stays while the sample is held).
                let refused = self
                    .rejected_joint
                    .is_some_and(|r| r.id == (j.seq, j.stamp_ns));
                if j.validate().is_ok() && !self.stamp_ahead(now_ns, j.stamp_ns) && !refused {
                    self.remember(j);
                }
            }
            let mut bits = self.source_fault;
            if joint.is_none() {
                bits |= fault::JOINT_STALE;
            }
            if sensor.is_none() {
                bits |= fault::SENSOR_STALE;
            }
            return Err(bits);
        };
        let mut bits = 0;
        let ahead = |stamp: u64| self.stamp_ahead(now_ns, stamp);
        let j_bits = sample_bits(j.validate())
            | if ahead(j.stamp_ns) {
                fault::STAMP_FUTURE
            } else {
                0
            };
        let s_bits = sample_bits(s.validate())
            | if ahead(s.stamp_ns) {
                fault::STAMP_FUTURE
            } else {
                0
            };
        let j_bits = refuse(
            &mut self.counters,
            &mut self.rejected_joint,
            j_bits,
            (j.seq, j.stamp_ns),
        );
        let s_bits = refuse(
            &mut self.counters,
            &mut self.rejected_sensor,
            s_bits,
            (s.seq, s.stamp_ns),
        );
        bits |= j_bits | s_bits | self.source_fault;
        self.plant_fault = 0;
        if bits == 0 {
            let p = self.plausibility(j, s);
            self.plant_fault = p & (fault::PLANT_WATCHDOG | fault::FOREIGN_COMMAND);
            bits |= p & !self.plant_fault;
        }
        if j_bits == 0 {
            self.remember(j);
        }
        bits |= self.staleness(now_ns, j, s);
        if bits == 0 && j.plant_state != PlantState::VelocityControl.code() {
            bits |= fault::PLANT_NOT_READY;
        }
        if bits != 0 {
            return Err(bits | self.plant_fault);
        }
        Ok((j, s))
    }

    /// Whether `stamp_ns` is beyond the tolerance after `now_ns`. One clock
    /// for every process: a sample is stamped before servod reads it, so a
    /// later stamp is another clock or a bug. It would never age; it is
    /// refused (and the loop never times a tick on it). Lockstep has no
    /// wall clock.
    fn stamp_ahead(&self, now_ns: u64, stamp_ns: u64) -> bool {
        !self.config.lockstep && stamp_ns > now_ns.saturating_add(shm_types::MAX_STAMP_AHEAD_NS)
    }

    /// Keeps a valid joint sample in the history (once, however many
    /// ticks hold it).
    fn remember(&mut self, j: &JointState) {
        let n = (j.n_joints as usize).min(MAX_DOF);
        self.history.push(j.seq, j.stamp_ns, &j.q[..n]);
    }

    /// `JOINT_STALE` / `SENSOR_STALE` bits of the samples.
    ///
    /// A camera sample stating its frame period T is stale once it has been
    /// the newest for more than K·T (K = `stale_frames`: K missed frames),
    /// measured on servod's clock (simulated time in lockstep) from when it
    /// was first seen, so its latency plays no part. Without a period the
    /// older rules hold: older than `max_sample_age`, or in lockstep not
    /// taken with this joint sample (a frozen camera keeps an old
    /// `joint_seq`).
    fn staleness(&mut self, now_ns: u64, j: &JointState, s: &SensorSample) -> u32 {
        let clock = if self.config.lockstep {
            j.sim_time_ns
        } else {
            now_ns
        };
        let id = (s.seq, s.stamp_ns);
        let arrival = match self.sensor_arrival {
            Some(a) if a.id == id => a,
            _ => SensorArrival {
                id,
                first_seen_ns: clock,
            },
        };
        self.sensor_arrival = Some(arrival);
        let max_age = self.config.max_sample_age_ns;
        let age = |stamp: u64| now_ns.saturating_sub(stamp);
        let mut bits = 0;
        if !self.config.lockstep && age(j.stamp_ns) > max_age {
            bits |= fault::JOINT_STALE;
        }
        let stale = if s.frame_period_ns > 0 {
            let held = clock.saturating_sub(arrival.first_seen_ns);
            held > u64::from(self.config.stale_frames) * u64::from(s.frame_period_ns)
        } else if self.config.lockstep {
            s.joint_seq != j.seq
        } else {
            age(s.stamp_ns) > max_age
        };
        if stale {
            bits |= fault::SENSOR_STALE;
        }
        bits
    }

    /// Fills `q_exposure` with the joint state at the camera sample's
    /// exposure: this joint sample when it names it, else the history's
    /// sample of its `joint_seq`, else q interpolated at its stamp (a camera
    /// process of its own). Returns whether it is this tick's joint state.
    /// A sample stating a frame period that cannot be paired is stale; one
    /// without (an older plant) falls back to this joint state.
    fn pair_exposure(&mut self, j: &JointState, s: &SensorSample) -> Result<bool, u32> {
        let n = (j.n_joints as usize).min(MAX_DOF);
        let current = |q: &mut [f64; MAX_DOF]| {
            q[..n].copy_from_slice(&j.q[..n]);
            Ok(true)
        };
        if s.joint_seq == j.seq {
            return current(&mut self.q_exposure);
        }
        let by_seq = s.joint_seq != 0
            && self
                .history
                .by_seq(s.joint_seq, &mut self.q_exposure[..n])
                .is_ok();
        if by_seq
            || self
                .history
                .at(s.stamp_ns, &mut self.q_exposure[..n])
                .is_ok()
        {
            return Ok(false);
        }
        if s.frame_period_ns > 0 {
            Err(fault::SENSOR_STALE)
        } else {
            current(&mut self.q_exposure)
        }
    }

    /// Faults of finite, well-formed samples (see `plausible`).
    fn plausibility(&mut self, j: &JointState, s: &SensorSample) -> u32 {
        let Ok(code) = RobotCode::try_from(j.robot) else {
            return fault::MALFORMED;
        };
        let last_sent = (self.tick > 0).then_some(self.command.seq);
        let robot = match self.task.model(code) {
            Ok(robot) => robot,
            Err(bits) => return bits,
        };
        self.plausible.check(j, s, robot, last_sent, self.tick)
    }

    /// Builds the task and runs the active law into `dq_law`.
    fn compute(&mut self, joint: &JointState, sensor: &SensorSample) -> u32 {
        let current = match self.pair_exposure(joint, sensor) {
            Ok(current) => current,
            Err(bits) => return bits,
        };
        let n = (joint.n_joints as usize).min(MAX_DOF);
        if let Err(bits) = self.task.build(joint, &self.q_exposure[..n], sensor) {
            return bits;
        }
        if !current {
            // Latency compensation: L and J of the exposure instant, the
            // robot state (and, predicting, the features) of now.
            self.task
                .builder
                .advance_to(&joint.q[..n], self.config.prediction);
        }
        let n = self.task.builder.dof();
        let time_s = if self.config.lockstep {
            joint.sim_time_ns as f64 * 1e-9
        } else {
            self.tick as f64 * self.config.period_ns as f64 * 1e-9
        };
        let dt_s = self.config.period_ns as f64 * 1e-9;
        let input = self.task.builder.input(time_s, dt_s);
        let law: &mut dyn ControlLaw = self.registry.get_mut(self.active);
        self.dq_law = [0.0; MAX_DOF];
        match law.compute(&input, &mut self.dq_law[..n]) {
            Ok(report) => self.report = report,
            // The inputs were checked finite: the law's own arithmetic failed.
            Err(LawError::NonFinite) => return fault::LAW_NON_FINITE,
            Err(_) => return fault::SOLVER,
        }
        if !self.dq_law.iter().all(|v| v.is_finite()) {
            return fault::NON_FINITE_COMMAND;
        }
        0
    }

    /// Applies the acceleration / jerk limits to the law's output (after
    /// the law, before the blend; see `servo::shaping`). The target is
    /// first scaled into the joint speed limits, so that the final
    /// saturation, which scales every joint at once, does not undo the
    /// shaping.
    fn shape(&mut self) {
        let Some(shaper) = self.shaper.as_mut() else {
            return;
        };
        saturate(&mut self.dq_law, self.task.builder.dq_max());
        let n = self.task.builder.dof();
        let dt_s = self.config.period_ns as f64 * 1e-9;
        self.shaped = shaper.shape(&mut self.dq_law[..n], dt_s);
        if self.shaped {
            self.counters.shaped_ticks += 1;
        }
    }

    /// Whether the shaper changed this tick's command.
    pub fn shaped(&self) -> bool {
        self.shaped
    }

    /// Bumpless output: ramps linearly from the command held at the last
    /// switch (or zero after a fault) to the law's output over `blend_s`.
    fn blend(&mut self, dq: &mut [f64; MAX_DOF]) {
        let b = self.blend_factor();
        for ((d, from), law) in dq.iter_mut().zip(&self.blend_from).zip(&self.dq_law) {
            *d = (1.0 - b) * from + b * law;
        }
    }

    fn blend_factor(&self) -> f64 {
        let ticks = self.config.blend_s * 1e9 / self.config.period_ns as f64;
        if ticks < 1.0 {
            return 1.0;
        }
        ((self.tick.saturating_sub(self.blend_start)) as f64 / ticks).min(1.0)
    }

    /// In a fault the command is zero, and leaving it ramps up from zero.
    fn enter_fault(&mut self) {
        if let Some(shaper) = self.shaper.as_mut() {
            // The arm is sent zero: the shaper starts again from rest.
            shaper.reset();
        }
        self.blend_from = [0.0; MAX_DOF];
        self.blend_start = self.tick + 1;
        self.blend_from_name = FixedText::new("fault");
    }

    fn fill_command(
        &mut self,
        dq: &[f64; MAX_DOF],
        joint: Option<&JointState>,
        sensor: Option<&SensorSample>,
    ) {
        let c = &mut self.command;
        // seq starts at 1 (0 = none, as on every payload); tick from 0.
        c.seq = self.tick + 1;
        c.tick = self.tick;
        c.stamp_ns = self.last_now_ns;
        c.fault = self.fault;
        c.dq = *dq;
        c.joint_seq = joint.map_or(0, |j| j.seq);
        c.joint_stamp_ns = joint.map_or(0, |j| j.stamp_ns);
        c.sensor_seq = sensor.map_or(0, |s| s.seq);
        c.sensor_stamp_ns = sensor.map_or(0, |s| s.stamp_ns);
    }

    fn fill_telemetry(&mut self, dq: &[f64; MAX_DOF]) {
        let healthy = self.fault == 0;
        let b = self.blend_factor_for_telemetry();
        let law = self.registry.get(self.active);
        let t = &mut self.telemetry;
        t.seq = self.tick + 1;
        t.tick = self.tick;
        t.stamp_ns = self.last_now_ns;
        t.fault = self.fault | self.external_fault;
        t.scheme = FixedText::new(law.name());
        t.blend = b;
        t.blend_from = if b < 1.0 {
            self.blend_from_name
        } else {
            FixedText::default()
        };
        t.dq = *dq;
        let n = self.task.builder.dof();
        let (q_min, q_max) = self.task.builder.q_limits();
        t.q = [0.0; MAX_DOF];
        t.joint_limit_distance = [0.0; MAX_DOF];
        for i in 0..n {
            let q = self.task.builder.q()[i];
            t.q[i] = q;
            let range = q_max[i] - q_min[i];
            t.joint_limit_distance[i] = ((q - q_min[i]).min(q_max[i] - q)) / range;
        }
        t.n_points = self.task.builder.n_points as u32;
        t.shaped = u32::from(self.shaped);
        t.points_px = self.task.builder.points_px;
        t.desired_px = self.task.builder.desired_px;
        t.error_px = self.task.builder.error_px;
        t.missed_deadlines = self.counters.missed_deadlines;
        t.worst_compute_ns = self.counters.worst_compute_ns;
        t.lambda = law.params().value_of("lambda").unwrap_or(f64::NAN);
        if healthy {
            let r = &self.report;
            t.error_norm = r.error_norm;
            t.lambda = r.lambda;
            t.secondary_cost = r.secondary_cost;
            t.task_rank = r.task_rank;
            t.projector_rank = r.projector_rank;
            t.active_constraints = r.active_constraints;
            t.alpha = r.alpha;
            let w = law.weights();
            let k = w.len().min(MAX_WEIGHTS);
            t.n_weights = k as u32;
            t.weights[..k].copy_from_slice(&w[..k]);
        }
    }

    fn blend_factor_for_telemetry(&self) -> f64 {
        if self.fault != 0 {
            0.0
        } else {
            self.blend_factor()
        }
    }

    /// Records the tick's timing (called by the loop after publishing).
    pub fn record_timing(
        &mut self,
        compute_ns: u64,
        tick_ns: u64,
        wake_jitter_ns: i64,
        missed: bool,
    ) {
        if missed {
            self.counters.missed_deadlines += 1;
        }
        self.counters.worst_compute_ns = self.counters.worst_compute_ns.max(compute_ns);
        let t = &mut self.telemetry;
        t.compute_ns = compute_ns;
        t.tick_ns = tick_ns;
        t.wake_jitter_ns = wake_jitter_ns;
        t.missed_deadlines = self.counters.missed_deadlines;
        t.worst_compute_ns = self.counters.worst_compute_ns;
    }

    /// Handles one client request at a tick boundary; writes the response.
    /// Never allocates: messages are formatted into the fixed text.
    pub fn handle(&mut self, req: &ControlRequest, resp: &mut ControlResponse) {
        // The status before the request, so that a refusal carries it too;
        // refreshed below once the request is applied.
        *resp = ControlResponse {
            id: req.id,
            applied_tick: self.tick,
            status: self.status(),
            ..Default::default()
        };
        let code = match req.kind() {
            Ok(code) => code,
            Err(e) => {
                return reply(
                    resp,
                    ResponseCode::Malformed,
                    format_args!("malformed request: {e}"),
                )
            }
        };
        if req.choice.as_str().is_none() {
            // An unreadable choice must not fall back to a numeric `value`.
            let why = if req.choice.len as usize > req.choice.bytes.len() {
                "is beyond capacity"
            } else {
                "is not valid UTF-8"
            };
            return reply(
                resp,
                ResponseCode::Malformed,
                format_args!("malformed request: choice (len {}) {why}", req.choice.len),
            );
        }
        match code {
            RequestCode::Status => {}
            RequestCode::Switch => self.switch(req.name.as_str().unwrap_or(""), resp),
            RequestCode::SetGain => {
                let scheme = self.scheme();
                self.set_param(scheme, "lambda", req, resp);
            }
            RequestCode::SetTarget => self.set_target(&req.values, resp),
            RequestCode::GetParam => self.get_param(req, resp),
            RequestCode::SetParam => {
                let full = req.name.as_str().unwrap_or("");
                match full.split_once('.') {
                    Some((scheme, name)) => self.set_param(scheme, name, req, resp),
                    None => reply(
                        resp,
                        ResponseCode::UnknownParameter,
                        format_args!(
                            "parameter {full:?} must be written scheme.name (e.g. classic.lambda)"
                        ),
                    ),
                }
            }
        }
        resp.status = self.status();
    }

    fn switch(&mut self, name: &str, resp: &mut ControlResponse) {
        let Some(i) = self.registry.index_of(name) else {
            return self.unknown_scheme(name, resp);
        };
        if i != self.active {
            self.blend_from = self.command.dq;
            self.blend_from_name = FixedText::new(self.scheme());
            self.blend_start = self.tick;
            self.active = i;
            self.registry.get_mut(i).reset();
        }
        resp.applied_tick = self.tick;
        reply(
            resp,
            ResponseCode::Ok,
            format_args!("switched to {name} at tick {}", self.tick),
        );
    }

    fn unknown_scheme(&self, name: &str, resp: &mut ControlResponse) {
        resp.code = ResponseCode::UnknownScheme.code();
        let m = &mut resp.message;
        let _ = write!(m, "unknown scheme {name:?}; available:");
        for n in self.registry.names() {
            let _ = write!(m, " {n}");
        }
    }

    fn set_param(
        &mut self,
        scheme: &str,
        name: &str,
        req: &ControlRequest,
        resp: &mut ControlResponse,
    ) {
        let Some(i) = self.registry.index_of(scheme) else {
            return self.unknown_scheme(scheme, resp);
        };
        let law = self.registry.get_mut(i);
        let choice = req.choice.as_str().unwrap_or("");
        let before = law
            .params()
            .index_of(name)
            .map(|k| (k, law.params().get(k)));
        let out = if choice.is_empty() {
            law.params_mut().set(name, req.value)
        } else {
            law.params_mut().set_choice(name, choice)
        };
        if out.is_ok() {
            if let Err(v) = crate::relations::check(scheme, law.params()) {
                // Undo: a value that breaks a relation changes nothing.
                if let Some((k, old)) = before {
                    let _ = law.params_mut().set_index(k, old);
                }
                resp.code = ResponseCode::OutOfRange.code();
                let mut prefix = FixedText::<32>::default();
                let _ = write!(prefix, "{scheme}.");
                let _ = v.describe(prefix.as_str().unwrap_or(""), &mut resp.message);
                return;
            }
        }
        match out {
            Ok(()) => {
                let v = law.params().value_of(name).unwrap_or(f64::NAN);
                reply(
                    resp,
                    ResponseCode::Ok,
                    format_args!("{scheme}.{name} = {v}"),
                );
            }
            Err(e) => {
                use servo::ParamError;
                let code = match e {
                    ParamError::Unknown | ParamError::UnknownChoice { .. } => {
                        ResponseCode::UnknownParameter
                    }
                    ParamError::NotFinite { .. } => ResponseCode::NotFinite,
                    ParamError::OutOfRange { .. } => ResponseCode::OutOfRange,
                };
                resp.code = code.code();
                let mut full = FixedText::<64>::default();
                let _ = write!(full, "{scheme}.{name}");
                let _ = e.describe(
                    full.as_str().unwrap_or(name),
                    law.params(),
                    &mut resp.message,
                );
            }
        }
    }

    fn get_param(&self, req: &ControlRequest, resp: &mut ControlResponse) {
        let name = req.name.as_str().unwrap_or("");
        let i = if name.is_empty() {
            Some(self.active)
        } else {
            self.registry.index_of(name)
        };
        let Some(i) = i else {
            return self.unknown_scheme(name, resp);
        };
        let law = self.registry.get(i);
        let specs = law.params().specs();
        let k = req.index as usize;
        let Some(spec) = specs.get(k) else {
            return reply(
                resp,
                ResponseCode::UnknownParameter,
                format_args!(
                    "{} has {} parameters; index {k} is beyond",
                    law.name(),
                    specs.len()
                ),
            );
        };
        let mut info = ParamInfo {
            unit: FixedText::new(spec.unit),
            value: law.params().get(k),
            default_value: spec.default,
            min: spec.min,
            max: spec.max,
            index: k as u32,
            count: specs.len() as u32,
            ..Default::default()
        };
        let _ = write!(info.name, "{}.{}", law.name(), spec.name);
        let _ = write!(info.help, "{}", spec.help);
        if !spec.choices.is_empty() {
            let _ = write!(info.help, " (choices:");
            for (ci, c) in spec.choices.iter().enumerate() {
                let _ = write!(info.help, " {ci}={c}");
            }
            let _ = write!(info.help, ")");
        }
        resp.param = info;
    }

    fn set_target(&mut self, v: &[f64; 6], resp: &mut ControlResponse) {
        let far = v[..3]
            .iter()
            .any(|x| x.abs() > crate::plausible::MAX_SCENE_M);
        let min_z = crate::plausible::MIN_TARGET_DEPTH_M;
        if v[2].is_nan()
            || v[2] < min_z
            || far
            || v[3..].iter().map(|x| x * x).sum::<f64>().sqrt() > core::f64::consts::PI
        {
            return reply(
                resp,
                ResponseCode::OutOfRange,
                format_args!(
                    "target: the target must be in front of the camera (t_z ≥ {min_z} m), \
                     within ±{} m, and |θu| ≤ 180°",
                    crate::plausible::MAX_SCENE_M
                ),
            );
        }
        self.task.builder.config.cd_m_o =
            kinematics::twist::pose([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
        reply(
            resp,
            ResponseCode::Ok,
            format_args!("target set at tick {}", self.tick),
        );
    }

    /// The state `servoctl status` shows.
    pub fn status(&self) -> StatusSnapshot {
        let law = self.registry.get(self.active);
        let cd = &self.task.builder.config.cd_m_o;
        let tu = kinematics::twist::thetau(&cd.rotation.to_rotation_matrix());
        let t = cd.translation.vector;
        StatusSnapshot {
            scheme: FixedText::new(law.name()),
            fault: self.fault | self.external_fault,
            lockstep: self.config.lockstep as u32,
            _pad0: 0,
            ticks: self.counters.ticks,
            missed_deadlines: self.counters.missed_deadlines,
            worst_compute_ns: self.counters.worst_compute_ns,
            rejected_samples: self.counters.rejected_samples,
            fault_ticks: self.counters.fault_ticks,
            lambda: law.params().value_of("lambda").unwrap_or(f64::NAN),
            error_norm: self.telemetry.error_norm,
            error_px: self.telemetry.error_px,
            period_ns: self.config.period_ns,
            uptime_ns: self.last_now_ns.saturating_sub(self.start_ns),
            pid: std::process::id(),
            rt_granted: self.rt_granted,
            rt_requested: self.rt_requested,
            _pad: 0,
            target: [t.x, t.y, t.z, tu.x, tu.y, tu.z],
            timing_mode: self.timing.mode,
            _pad2: 0,
            phase_ns: self.timing.phase_ns,
            sample_ticks: self.timing.sample_ticks,
            deadline_ticks: self.timing.deadline_ticks,
        }
    }

    /// Sets a scheme parameter from the configuration file (start-up only).
    pub fn apply_param(
        &mut self,
        scheme: &str,
        name: &str,
        value: &crate::param_value::ParamValue,
    ) -> Result<(), servo::ParamError> {
        use crate::param_value::ParamValue;
        let i = self
            .registry
            .index_of(scheme)
            .ok_or(servo::ParamError::Unknown)?;
        let params = self.registry.get_mut(i).params_mut();
        match value {
            ParamValue::Number(v) => params.set(name, *v),
            ParamValue::Choice(c) => params.set_choice(name, c),
        }
    }

    /// ‖q̇‖ of the last command (tests).
    pub fn command_norm(&self) -> f64 {
        norm(&self.command.dq)
    }
}

/// The fault bits of a sample's `validate` result.
fn sample_bits(r: Result<(), MalformedSample>) -> u32 {
    match r {
        Ok(()) => 0,
        Err(MalformedSample::NonFinite(_)) => fault::NON_FINITE,
        Err(_) => fault::MALFORMED,
    }
}

/// Counts a refused sample (`bits` ≠ 0) once, however many ticks hold it
/// (`rejected_samples` counts samples, not ticks), and keeps it refused
/// while held; returns the sample's refusal bits.
fn refuse(c: &mut Counters, last: &mut Option<Refusal>, bits: u32, id: (u64, u64)) -> u32 {
    match last {
        // The sample refused last, held: it stays refused (a stamp that
        // was ahead of the clock is not made good by the clock catching
        // up while the plant is silent).
        Some(r) if r.id == id => {
            r.bits |= bits;
            r.bits
        }
        _ => {
            if bits != 0 {
                c.rejected_samples += 1;
                *last = Some(Refusal { id, bits });
            }
            bits
        }
    }
}

/// The last sample refused on one service: its (seq, stamp) and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Refusal {
    id: (u64, u64),
    bits: u32,
}

/// Scales `dq` uniformly so that no joint exceeds its maximum speed (the
/// direction of motion is kept, as the plant's servo does). Entries beyond
/// `dq_max.len()` are zeroed. Returns true when the command was scaled.
fn saturate(dq: &mut [f64; MAX_DOF], dq_max: &[f64]) -> bool {
    let n = dq_max.len().min(MAX_DOF);
    let mut scale: f64 = 1.0;
    for (v, max) in dq.iter().zip(dq_max) {
        if v.abs() > *max {
            scale = scale.min(max / v.abs());
        }
    }
    for v in dq.iter_mut().skip(n) {
        *v = 0.0;
    }
    if scale >= 1.0 {
        return false;
    }
    for v in dq.iter_mut() {
        *v *= scale;
    }
    true
}

fn reply(resp: &mut ControlResponse, code: ResponseCode, msg: core::fmt::Arguments) {
    resp.code = code.code();
    resp.message = FixedText::default();
    let _ = resp.message.write_fmt(msg);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::param_value::ParamValue;
    use sim_plant::{Plant, PlantConfig, Stamp};

    const NOW_NS: u64 = 5_000_000_000;

    fn controller(scheme: &str, lockstep: bool) -> Controller {
        let config = ControllerConfig {
            lockstep,
            initial_scheme: scheme.into(),
            blend_s: 0.0,
            ..ControllerConfig::default()
        };
        Controller::new(config, TaskConfig::default()).expect("known scheme")
    }

    /// The default scene's samples, stamped `NOW_NS`.
    fn samples() -> (JointState, SensorSample) {
        let mut plant = Plant::new(PlantConfig::default()).expect("default plant");
        let out = plant.sample(Stamp {
            seq: 7,
            stamp_ns: NOW_NS,
        });
        (out.joint.expect("joint"), out.sensor.expect("sensor"))
    }

    #[test]
    fn saturation_scales_the_whole_command_so_every_joint_is_within_its_speed() {
        let mut dq = [1.4, -0.35, 0.7, 0.0, 0.1, 0.2, 0.0];
        assert!(saturate(&mut dq, &[0.7; 6]), "1.4 > 0.7 must be scaled");
        assert_eq!(
            dq,
            [0.7, -0.175, 0.35, 0.0, 0.05, 0.1, 0.0],
            "uniform scale 1/2"
        );
        let mut small = [0.1, 0.2, 0.0, 0.0, 0.0, 9.0, 0.0];
        assert!(
            !saturate(&mut small, &[0.7; 5]),
            "nothing beyond the limits"
        );
        assert_eq!(small[5], 0.0, "joints the robot does not have get zero");
    }

    #[test]
    fn a_high_gain_command_never_exceeds_the_robots_speed_limits() {
        let mut ctl = controller("classic", false);
        let lambda = ParamValue::Number(20.0);
        ctl.apply_param("classic", "lambda", &lambda)
            .expect("λ = 20 is in range");
        let (j, s) = samples();
        let dq = ctl.step(NOW_NS, Some(&j), Some(&s)).dq;
        assert_eq!(ctl.fault(), 0, "healthy samples");
        let dq_max = ctl.builder().dq_max().to_vec();
        let at_max = dq
            .iter()
            .zip(&dq_max)
            .any(|(v, m)| (v.abs() - m).abs() < 1e-12);
        assert!(at_max, "λ = 20 from the default pose saturates: {dq:?}");
        for (i, (v, m)) in dq.iter().zip(&dq_max).enumerate() {
            assert!(v.abs() <= *m, "joint {i}: {v} beyond {m} rad/s");
        }
        assert_eq!(ctl.counters.saturated_ticks, 1, "the saturation is counted");
    }

    #[test]
    fn in_lockstep_a_camera_sample_of_another_instant_is_stale() {
        let mut ctl = controller("classic", true);
        let (j, mut s) = samples();
        ctl.step(0, Some(&j), Some(&s));
        assert_eq!(ctl.fault(), 0, "samples of the same instant are fresh");
        s.joint_seq = j.seq - 1;
        let dq = ctl.step(0, Some(&j), Some(&s)).dq;
        assert_eq!(ctl.fault(), fault::SENSOR_STALE, "a frozen camera is stale");
        assert_eq!(dq, [0.0; MAX_DOF], "zero velocity while stale");
    }

    #[test]
    fn a_sample_stamped_beyond_the_tolerance_in_the_future_is_refused_as_stamp_future() {
        for ahead_ns in [15_000_000, 10_000_000_000] {
            let mut ctl = controller("classic", false);
            let (mut j, s) = samples();
            j.stamp_ns = NOW_NS + ahead_ns;
            let dq = ctl.step(NOW_NS, Some(&j), Some(&s)).dq;
            assert_eq!(
                ctl.fault(),
                fault::STAMP_FUTURE,
                "a stamp {ahead_ns} ns ahead cannot age, got {}",
                fault::describe(ctl.fault())
            );
            assert_eq!(dq, [0.0; MAX_DOF], "zero velocity");
            assert_eq!(ctl.counters.rejected_samples, 1, "refused and counted");
        }
        let mut ctl = controller("classic", false);
        let (mut j, s) = samples();
        j.stamp_ns = NOW_NS + shm_types::MAX_STAMP_AHEAD_NS;
        ctl.step(NOW_NS, Some(&j), Some(&s));
        assert_eq!(ctl.fault(), 0, "within the stated tolerance");
    }

    #[test]
    fn a_sample_refused_as_stamp_future_stays_refused_when_the_clock_catches_up() {
        let mut ctl = controller("classic", false);
        let (mut j, s) = samples();
        j.stamp_ns = NOW_NS + 15_000_000;
        ctl.step(NOW_NS, Some(&j), Some(&s));
        assert_eq!(ctl.fault(), fault::STAMP_FUTURE, "refused");
        // The plant falls silent: 14.5 ms later the held sample's stamp is
        // within the tolerance and not yet old.
        let dq = ctl.step(NOW_NS + 14_500_000, Some(&j), Some(&s)).dq;
        assert_ne!(ctl.fault() & fault::STAMP_FUTURE, 0, "still refused");
        assert_eq!(dq, [0.0; MAX_DOF], "never used");
        assert_eq!(ctl.counters.rejected_samples, 1, "one sample");
        j.seq += 1;
        j.stamp_ns = NOW_NS + 15_000_000;
        ctl.step(NOW_NS + 15_000_000, Some(&j), Some(&s));
        assert_eq!(ctl.fault(), 0, "a good sample after it is used");
    }

    #[test]
    fn a_refused_sample_held_over_several_ticks_is_counted_once() {
        let mut ctl = controller("classic", false);
        let (mut j, s) = samples();
        j.q[0] = f64::NAN;
        for k in 0..3 {
            ctl.step(NOW_NS + k * 1_000_000, Some(&j), Some(&s));
        }
        assert_eq!(ctl.fault(), fault::NON_FINITE, "refused");
        assert_eq!(ctl.counters.rejected_samples, 1, "one sample, three ticks");
        j.seq += 1;
        j.stamp_ns += 1_000_000;
        ctl.step(NOW_NS + 3_000_000, Some(&j), Some(&s));
        assert_eq!(
            ctl.counters.rejected_samples, 2,
            "the next bad sample counts"
        );
    }

    #[test]
    fn the_first_command_has_seq_1_and_tick_0() {
        let mut ctl = controller("classic", false);
        let (j, s) = samples();
        let c = *ctl.step(NOW_NS, Some(&j), Some(&s));
        assert_eq!(
            (c.seq, c.tick),
            (1, 0),
            "seq from 1 (0 = none), tick from 0"
        );
        assert_eq!(ctl.telemetry.seq, 1, "telemetry too");
        let c = *ctl.step(NOW_NS, Some(&j), Some(&s));
        assert_eq!((c.seq, c.tick), (2, 1), "one per tick");
    }

    #[test]
    fn a_plant_reporting_nothing_applied_during_its_watchdog_stop_is_not_a_foreign_commander() {
        let mut ctl = controller("classic", false);
        let (mut j, s) = samples();
        for k in 0..20u64 {
            // Ticks 5..10: the plant's watchdog holds zero, nothing applied.
            let stopped = (5..10).contains(&k);
            j.applied_command_seq = if stopped || k == 0 {
                0
            } else {
                ctl.command.seq
            };
            j.plant_flags = if stopped {
                shm_types::plant_flag::WATCHDOG
            } else {
                0
            };
            j.seq += 1;
            j.stamp_ns = NOW_NS + k * 1_000_000;
            ctl.step(j.stamp_ns, Some(&j), Some(&s));
            let expect = if stopped { fault::PLANT_WATCHDOG } else { 0 };
            assert_eq!(
                ctl.fault(),
                expect,
                "tick {k}: {}",
                fault::describe(ctl.fault())
            );
        }
    }

    #[test]
    fn a_set_that_breaks_a_relation_between_parameters_is_refused_naming_both_and_changes_nothing()
    {
        let mut ctl = controller("classic", false);
        let e_1 = ctl
            .registry
            .get(ctl.registry.index_of("fusion").unwrap())
            .params()
            .value_of("e_1")
            .unwrap();
        let mut req = ControlRequest::new(RequestCode::SetParam);
        req.name = FixedText::new("fusion.e_0");
        req.value = e_1 + 0.1;
        let mut resp = ControlResponse::default();
        ctl.handle(&req, &mut resp);
        assert_eq!(
            resp.code,
            ResponseCode::OutOfRange.code(),
            "{}",
            resp.message
        );
        let m = resp.message.as_str().unwrap_or("");
        assert!(
            m.contains("fusion.e_0") && m.contains("fusion.e_1"),
            "both keys: {m}"
        );
        let p = ctl
            .registry
            .get(ctl.registry.index_of("fusion").unwrap())
            .params();
        assert!(p.value_of("e_0").unwrap() < e_1, "nothing changed");
        let mut target = ControlRequest::new(RequestCode::SetTarget);
        target.values = [0.0, 0.0, 1e-300, 0.0, 0.0, 0.0];
        ctl.handle(&target, &mut resp);
        assert_eq!(
            resp.code,
            ResponseCode::OutOfRange.code(),
            "a target 1e-300 m away"
        );
    }

    #[test]
    fn a_second_plant_on_the_namespace_stops_the_arm() {
        let mut ctl = controller("classic", false);
        let (j, s) = samples();
        ctl.source_fault = fault::SECOND_PLANT;
        let dq = ctl.step(NOW_NS, Some(&j), Some(&s)).dq;
        assert_eq!(
            ctl.fault() & fault::SECOND_PLANT,
            fault::SECOND_PLANT,
            "named"
        );
        assert_eq!(dq, [0.0; MAX_DOF], "zero velocity");
    }

    #[test]
    fn a_camera_without_a_positive_focal_length_is_malformed() {
        let mut ctl = controller("classic", false);
        let (j, mut s) = samples();
        s.camera.px = 0.0;
        ctl.step(NOW_NS, Some(&j), Some(&s));
        assert_eq!(ctl.fault(), fault::MALFORMED, "px = 0 cannot project");
    }

    #[test]
    fn an_unreadable_choice_is_malformed_and_changes_nothing() {
        let mut ctl = controller("classic", false);
        let mut req = ControlRequest::new(RequestCode::SetParam);
        req.name = FixedText::new("classic.lambda");
        req.value = 0.7;
        req.choice.len = 1000;
        let mut resp = ControlResponse::default();
        ctl.handle(&req, &mut resp);
        assert_eq!(
            resp.code,
            ResponseCode::Malformed.code(),
            "bad choice text: {}",
            resp.message
        );
        assert_eq!(
            ctl.status().lambda,
            0.5,
            "the numeric value must not be applied instead"
        );
    }

    #[test]
    fn a_configured_robot_refuses_samples_of_another_robot_as_a_model_mismatch() {
        let mut ctl = controller("classic", false);
        let panda = kinematics::by_name("panda_dh").expect("built in");
        ctl.set_robot(RobotCode::PandaDh, panda);
        let (j, s) = samples();
        let dq = ctl.step(NOW_NS, Some(&j), Some(&s)).dq;
        assert_ne!(
            ctl.fault() & fault::MODEL_MISMATCH,
            0,
            "a Viper sample for a Panda"
        );
        assert!(dq.iter().all(|v| *v == 0.0), "zero velocity: {dq:?}");
        let mut ctl = controller("classic", false);
        let viper = kinematics::by_name("viper850").expect("built in");
        ctl.set_robot(RobotCode::ViperS850, viper);
        ctl.step(NOW_NS, Some(&j), Some(&s));
        assert_eq!(ctl.fault(), 0, "the configured robot's samples servo");
    }
}
