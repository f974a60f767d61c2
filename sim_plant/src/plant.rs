//! `Plant`: the emulated servo interface of the arm and its cameras, usable
//! in-process (tests, experiments) or behind IPC (`viper-sim`).
//!
//! One `step` per period: take the freshest valid command (or hold the last
//! one until the watchdog expires), saturate it uniformly, integrate without
//! crossing a hard limit. `sample` then produces the stamped `JointState` and
//! `SensorSample` of that instant, with any injected fault applied.
//! Nothing here allocates after `Plant::new`.

use crate::config::{ConfigError, PlantConfig, RobotModel};
use crate::faults::{FaultError, FaultSet};
use crate::scene::Scene;
use crate::servo::{self, JointLimits};
use kinematics::{Robot, MAX_DOF};
use nalgebra::Isometry3;
use shm_types::{
    plant_flag, FixedText, JointState, JointVelocityCommand, MalformedSample, PlantFault,
    PlantRequest, PlantRequestCode, PlantResponse, PlantState, ResponseCode, SensorSample,
    FORMAT_VERSION,
};

/// Seq and monotonic stamp given to the samples of one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stamp {
    pub seq: u64,
    /// CLOCK_MONOTONIC, ns.
    pub stamp_ns: u64,
}

/// What the plant publishes at one instant; `None` while a dropout fault is active.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outputs {
    pub joint: Option<JointState>,
    pub sensor: Option<SensorSample>,
}

/// Counters since start (read by the binary's reporter and by tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlantCounters {
    pub steps: u64,
    /// Valid commands applied in velocity control.
    pub commands_applied: u64,
    /// Commands that failed `JointVelocityCommand::validate` (treated as absent).
    pub commands_rejected: u64,
    /// Valid commands received while stopped or in emergency stop.
    pub commands_ignored: u64,
    /// Times the watchdog stopped the arm.
    pub watchdog_trips: u64,
    /// Steps in which the command was saturated.
    pub saturated_steps: u64,
}

/// Why a joint configuration was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("joint positions must be finite")]
    NonFinite,
    #[error("joint {joint}: {q} is outside [{q_min}, {q_max}]")]
    OutOfLimits {
        joint: usize,
        q: f64,
        q_min: f64,
        q_max: f64,
    },
    #[error("teleport is only allowed while stopped or before the first command")]
    Refused,
}

/// The answer to a `PlantRequest`, and whether the current sample is now
/// outdated (the joints jumped), so that a lockstep plant must publish a new one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RequestOutcome {
    pub response: PlantResponse,
    pub resample: bool,
}

/// The emulated arm, servo controller and cameras.
#[derive(Debug, Clone)]
pub struct Plant {
    cfg: PlantConfig,
    model: RobotModel,
    limits: JointLimits,
    scene: Scene,
    state: PlantState,
    q0: [f64; MAX_DOF],
    q: [f64; MAX_DOF],
    /// Velocity applied in the last step (after saturation and limits).
    dq: [f64; MAX_DOF],
    /// Velocity set point held from the last command.
    dq_cmd: [f64; MAX_DOF],
    pending: Option<JointVelocityCommand>,
    limit_flags: [u8; MAX_DOF],
    limit_hit: bool,
    watchdog: bool,
    lockstep: bool,
    time_ns: u64,
    watchdog_ns: u64,
    last_command_ns: Option<u64>,
    applied_command_seq: u64,
    counters: PlantCounters,
    faults: FaultSet,
    frozen: Option<SensorSample>,
    last_sensor: SensorSample,
    last_stamp: Stamp,
    /// The exact-feature camera at its own rate, when set.
    frames: Option<crate::frames::FrameQueue>,
}

fn seconds_to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9).round() as u64
    } else {
        0
    }
}

impl Plant {
    /// Validates the configuration and builds the plant at its initial q.
    pub fn new(cfg: PlantConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let setup = cfg.joints()?;
        let r = setup.model.robot();
        let limits = JointLimits {
            dof: setup.dof,
            q_min: r.q_min(),
            q_max: r.q_max(),
            dq_max: r.dq_max(),
        };
        let scene = Scene::new(&cfg, &r.f_m_e(&setup.q0));
        let state = if cfg.start_stopped {
            PlantState::Stopped
        } else {
            PlantState::VelocityControl
        };
        let mut plant = Self {
            watchdog_ns: seconds_to_ns(cfg.watchdog_s),
            cfg,
            model: setup.model,
            limits,
            scene,
            state,
            q0: setup.q0,
            q: setup.q0,
            dq: [0.0; MAX_DOF],
            dq_cmd: [0.0; MAX_DOF],
            pending: None,
            limit_flags: [0; MAX_DOF],
            limit_hit: false,
            watchdog: false,
            lockstep: false,
            time_ns: 0,
            last_command_ns: None,
            applied_command_seq: 0,
            counters: PlantCounters::default(),
            faults: FaultSet::default(),
            frozen: None,
            last_sensor: SensorSample::default(),
            last_stamp: Stamp::default(),
            frames: None,
        };
        plant.update_limit_flags();
        plant.last_sensor = plant.sensor_sample();
        Ok(plant)
    }

    /// Offers a command received since the last step; the newest valid one
    /// is applied at the next step. Invalid ones are counted and dropped.
    pub fn receive_command(&mut self, cmd: &JointVelocityCommand) -> Result<(), MalformedSample> {
        if let Err(e) = cmd.validate() {
            self.counters.commands_rejected += 1;
            return Err(e);
        }
        self.pending = Some(*cmd);
        Ok(())
    }

    /// Advances by `dt_s`: applies `cmd` (or a command passed to
    /// `receive_command`) if fresh and valid, else holds the last one until
    /// the watchdog expires; saturates and integrates within the hard limits.
    pub fn step(&mut self, cmd: Option<&JointVelocityCommand>, dt_s: f64) {
        self.advance(cmd, dt_s);
        self.counters.steps += 1;
    }

    /// [`Plant::step`] without counting a step: one segment of a period in
    /// which the set-point changed (`apply`).
    pub fn advance(&mut self, cmd: Option<&JointVelocityCommand>, dt_s: f64) {
        if let Some(c) = cmd {
            // A rejected command is counted there and treated as absent.
            let _ = self.receive_command(c);
        }
        self.take_pending();
        self.update_watchdog();
        let mut dq = if self.state == PlantState::VelocityControl {
            self.dq_cmd
        } else {
            [0.0; MAX_DOF]
        };
        if servo::saturate(&mut dq, &self.limits, &mut self.limit_flags) < 1.0 {
            self.counters.saturated_steps += 1;
        }
        let dt_ns = seconds_to_ns(dt_s);
        let hit = servo::integrate(
            &mut self.q,
            &mut dq,
            dt_ns as f64 * 1e-9,
            &self.limits,
            &mut self.limit_flags,
        );
        self.limit_hit |= hit;
        self.dq = dq;
        self.time_ns = self.time_ns.saturating_add(dt_ns);
    }

    fn take_pending(&mut self) {
        let Some(c) = self.pending.take() else { return };
        if self.state != PlantState::VelocityControl {
            self.counters.commands_ignored += 1;
            return;
        }
        let n = self.limits.dof;
        self.dq_cmd = [0.0; MAX_DOF];
        self.dq_cmd[..n].copy_from_slice(&c.dq[..n]);
        self.last_command_ns = Some(self.time_ns);
        self.applied_command_seq = c.seq;
        self.counters.commands_applied += 1;
    }

    fn update_watchdog(&mut self) {
        let expired = match self.last_command_ns {
            Some(t) => self.time_ns.saturating_sub(t) > self.watchdog_ns,
            None => true,
        };
        let tripped = expired && self.state == PlantState::VelocityControl;
        if tripped {
            if !self.watchdog && self.last_command_ns.is_some() {
                self.counters.watchdog_trips += 1;
            }
            self.dq_cmd = [0.0; MAX_DOF];
        }
        self.watchdog = tripped;
    }

    /// `applied_command_seq` as the contract defines it: the seq of the
    /// command whose velocity the plant applies now, 0 when it applies none
    /// (before the first command, while its watchdog holds zero, while
    /// stopped or e-stopped).
    fn applied_seq_now(&self) -> u64 {
        if self.watchdog || self.state != PlantState::VelocityControl {
            0
        } else {
            self.applied_command_seq
        }
    }

    /// The joint state now, with `seq` and `stamp_ns` of the last `sample`.
    pub fn joint_state(&self) -> JointState {
        let mut plant_flags = 0;
        if self.watchdog {
            plant_flags |= plant_flag::WATCHDOG;
        }
        if self.lockstep {
            plant_flags |= plant_flag::LOCKSTEP;
        }
        if self.limit_hit {
            plant_flags |= plant_flag::LIMIT_HIT;
        }
        let n = self.limits.dof;
        let mut q_min = [0.0; MAX_DOF];
        let mut q_max = [0.0; MAX_DOF];
        q_min[..n].copy_from_slice(&self.limits.q_min[..n]);
        q_max[..n].copy_from_slice(&self.limits.q_max[..n]);
        JointState {
            format_version: FORMAT_VERSION,
            robot: self.model.code().code(),
            seq: self.last_stamp.seq,
            stamp_ns: self.last_stamp.stamp_ns,
            sim_time_ns: self.time_ns,
            n_joints: n as u32,
            plant_state: self.state.code(),
            plant_flags,
            limit_flags: self.limit_flags,
            _pad: [0; 8 - MAX_DOF],
            _pad2: 0,
            q: self.q,
            dq: self.dq,
            q_min,
            q_max,
            applied_command_seq: self.applied_seq_now(),
        }
    }

    /// What the cameras see now (seq, stamps as of the last `sample`), no fault applied.
    pub fn sensor_sample(&self) -> SensorSample {
        let mut s = SensorSample {
            seq: self.last_stamp.seq,
            stamp_ns: self.last_stamp.stamp_ns,
            joint_seq: self.last_stamp.seq,
            ..SensorSample::default()
        };
        self.scene.observe(&self.f_m_e(), self.time_s(), &mut s);
        s
    }

    /// Both samples of this instant, stamped (sensor `joint_seq` = joint
    /// `seq`), with the active faults applied.
    pub fn sample(&mut self, stamp: Stamp) -> Outputs {
        self.last_stamp = stamp;
        let now = self.time_ns;
        let mut joint = self.joint_state();
        let mut sensor = self.sensor_sample();
        if self.faults.active(PlantFault::JointInf, now) {
            joint.q[..self.limits.dof].fill(f64::INFINITY);
        }
        if self.faults.active(PlantFault::PointsHidden, now) {
            sensor.points.iter_mut().skip(1).for_each(|p| p.visible = 0);
        }
        if self.faults.active(PlantFault::SensorNan, now) {
            for p in sensor.points.iter_mut().take(sensor.n_points as usize) {
                (p.x, p.y, p.u_px, p.v_px, p.z_m) =
                    (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN);
            }
        }
        match (
            self.faults.active(PlantFault::SensorFrozen, now),
            self.frozen,
        ) {
            (true, Some(old)) => sensor = old,
            _ => {
                self.frozen = None;
                self.last_sensor = sensor;
            }
        }
        let sensor = match self.frames.as_mut() {
            Some(frames) => frames.on_sample(now, &sensor),
            None => Some(sensor),
        };
        Outputs {
            joint: (!self.faults.active(PlantFault::JointDropout, now)).then_some(joint),
            sensor: sensor.filter(|_| !self.faults.active(PlantFault::SensorDropout, now)),
        }
    }

    /// Exposes the exact camera samples at their own rate and latency
    /// (`frames`) instead of with every joint sample; `None`: every sample.
    pub fn set_frame_timing(&mut self, timing: Option<crate::frames::FrameTiming>) {
        self.frames = timing.map(crate::frames::FrameQueue::new);
    }

    /// Serves one `PlantRequest`. Bad input gets an error response, never a panic.
    pub fn handle_request(&mut self, req: &PlantRequest) -> RequestOutcome {
        let mut resample = false;
        let result = self.apply_request(req, &mut resample);
        let (code, message) = match result {
            Ok(m) => (ResponseCode::Ok, m),
            Err(e) => e,
        };
        let response = PlantResponse {
            format_version: FORMAT_VERSION,
            code: code.code(),
            id: req.id,
            message: FixedText::new(&message),
            _pad: 0,
            joint_state: self.joint_state(),
        };
        RequestOutcome { response, resample }
    }

    fn apply_request(
        &mut self,
        req: &PlantRequest,
        resample: &mut bool,
    ) -> Result<String, (ResponseCode, String)> {
        if req.format_version != FORMAT_VERSION {
            let m = format!(
                "format version {}, expected {FORMAT_VERSION}",
                req.format_version
            );
            return Err((ResponseCode::Malformed, m));
        }
        let code = PlantRequestCode::try_from(req.code).map_err(|e| {
            (
                ResponseCode::Malformed,
                format!("{e}: use 0..=5 (status, enable, stop, e-stop, teleport, fault)"),
            )
        })?;
        match code {
            PlantRequestCode::Status => Ok(format!("{:?}", self.state)),
            PlantRequestCode::Enable => {
                self.set_state(PlantState::VelocityControl);
                Ok("velocity control enabled".into())
            }
            PlantRequestCode::Stop => {
                self.set_state(PlantState::Stopped);
                Ok("stopped".into())
            }
            PlantRequestCode::EmergencyStop => {
                self.set_state(PlantState::EmergencyStop);
                Ok("emergency stop: send enable to resume".into())
            }
            PlantRequestCode::Teleport => {
                self.teleport(req.q)
                    .map_err(|e| (teleport_code(&e), e.to_string()))?;
                *resample = true;
                Ok("teleported".into())
            }
            PlantRequestCode::InjectFault => self.inject(req.fault, req.duration_s),
        }
    }

    fn inject(&mut self, fault: u32, duration_s: f64) -> Result<String, (ResponseCode, String)> {
        let fault = PlantFault::try_from(fault)
            .map_err(|e| (ResponseCode::Malformed, format!("{e}: use 0..=5")))?;
        self.faults
            .inject(fault, self.time_ns, duration_s)
            .map_err(|e: FaultError| (ResponseCode::OutOfRange, e.to_string()))?;
        if fault == PlantFault::SensorFrozen {
            self.frozen = Some(self.last_sensor);
        }
        Ok(format!("{fault:?} for {duration_s} s"))
    }

    /// Changes the servo state; the next motion needs a fresh command.
    pub fn set_state(&mut self, state: PlantState) {
        self.state = state;
        self.dq_cmd = [0.0; MAX_DOF];
        self.pending = None;
        self.last_command_ns = None;
    }

    /// Moves the joints instantly (while stopped, or before the first applied command).
    pub fn teleport(&mut self, q: [f64; MAX_DOF]) -> Result<(), PlantError> {
        if self.state == PlantState::VelocityControl && self.counters.commands_applied > 0 {
            return Err(PlantError::Refused);
        }
        self.set_q(q)
    }

    /// Sets the joint positions (no state check; for tests and experiments).
    pub fn set_q(&mut self, q: [f64; MAX_DOF]) -> Result<(), PlantError> {
        let n = self.limits.dof;
        if !shm_types::all_finite(&q[..n]) {
            return Err(PlantError::NonFinite);
        }
        for (i, &qi) in q.iter().enumerate().take(n) {
            let (q_min, q_max) = (self.limits.q_min[i], self.limits.q_max[i]);
            if qi < q_min || qi > q_max {
                return Err(PlantError::OutOfLimits {
                    joint: i + 1,
                    q: qi,
                    q_min,
                    q_max,
                });
            }
        }
        self.q = [0.0; MAX_DOF];
        self.q[..n].copy_from_slice(&q[..n]);
        self.dq = [0.0; MAX_DOF];
        self.update_limit_flags();
        Ok(())
    }

    fn update_limit_flags(&mut self) {
        let mut zero = [0.0; MAX_DOF];
        let mut q = self.q;
        servo::integrate(&mut q, &mut zero, 0.0, &self.limits, &mut self.limit_flags);
    }

    /// Injects a fault for `duration_s` of plant time (0 clears it).
    pub fn inject_fault(&mut self, fault: PlantFault, duration_s: f64) -> Result<(), FaultError> {
        self.inject(fault.code(), duration_s)
            .map(|_| ())
            .map_err(|_| FaultError::Duration)
    }

    /// Marks the samples as produced in lockstep (`plant_flag::LOCKSTEP`).
    pub fn set_lockstep(&mut self, on: bool) {
        self.lockstep = on;
    }

    pub fn q(&self) -> [f64; MAX_DOF] {
        self.q
    }

    /// Velocity applied in the last step.
    pub fn dq(&self) -> [f64; MAX_DOF] {
        self.dq
    }

    /// True once a joint has been stopped at a hard limit (latched).
    pub fn limit_hit(&self) -> bool {
        self.limit_hit
    }

    /// True while the watchdog holds the arm.
    pub fn watchdog_active(&self) -> bool {
        self.watchdog
    }

    pub fn state(&self) -> PlantState {
        self.state
    }

    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    /// The configuration with the model's defaults written out (q0, limits,
    /// speeds), as `viper-sim --print-config` shows it.
    pub fn effective_config(&self) -> PlantConfig {
        let n = self.limits.dof;
        let mut cfg = self.cfg.clone();
        cfg.q0 = Some(self.q0[..n].to_vec());
        cfg.limits.q_min = Some(self.limits.q_min[..n].to_vec());
        cfg.limits.q_max = Some(self.limits.q_max[..n].to_vec());
        cfg.limits.dq_max = Some(self.limits.dq_max[..n].to_vec());
        cfg
    }

    pub fn robot(&self) -> &dyn Robot {
        self.model.robot()
    }

    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn counters(&self) -> &PlantCounters {
        &self.counters
    }

    /// Active faults as bits `1 << PlantFault code`.
    pub fn active_faults(&self) -> u32 {
        self.faults.active_bits(self.time_ns)
    }

    /// Simulated time since start, ns.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    pub fn time_s(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// Integration period of the configuration, s.
    pub fn period_s(&self) -> f64 {
        self.cfg.period_s
    }

    /// End-effector pose fMe at the current q.
    pub fn f_m_e(&self) -> Isometry3<f64> {
        self.model.robot().f_m_e(&self.q)
    }

    /// True target pose in the eye-in-hand camera frame, cMo.
    pub fn c_m_o(&self) -> Isometry3<f64> {
        self.scene.c_m_o(&self.f_m_e())
    }
}

fn teleport_code(e: &PlantError) -> ResponseCode {
    match e {
        PlantError::NonFinite => ResponseCode::NotFinite,
        PlantError::OutOfLimits { .. } => ResponseCode::OutOfRange,
        PlantError::Refused => ResponseCode::Refused,
    }
}
