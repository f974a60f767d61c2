//! `Sim`: one plant, one controller, one tick at a time.

use daemon::config::{ParamValue, RobotChoice};
use daemon::controller::{Controller, ControllerConfig};
use daemon::robot::{ConfiguredRobot, LimitsConfig};
use servo::task::TaskConfig;
use shm_types::{
    fault, plant_flag, ControlRequest, ControlResponse, FixedText, RequestCode, ResponseCode,
    MAX_JOINTS, MAX_POINTS,
};
use sim_plant::{Plant, PlantConfig, Stamp};

/// What a simulation runs.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub plant: PlantConfig,
    pub task: TaskConfig,
    pub scheme: String,
    /// (scheme, parameter, value) applied before the first tick.
    pub params: Vec<(String, String, ParamValue)>,
    /// Blend time of switches, s (0 in most experiments: no ramp at start).
    pub blend_s: f64,
}

impl SimConfig {
    pub fn new(scheme: &str) -> Self {
        Self {
            plant: PlantConfig::default(),
            task: TaskConfig::default(),
            scheme: scheme.into(),
            params: Vec::new(),
            blend_s: 0.0,
        }
    }

    /// Adds a numeric parameter of the active scheme.
    pub fn param(mut self, name: &str, value: f64) -> Self {
        self.params
            .push((self.scheme.clone(), name.into(), ParamValue::Number(value)));
        self
    }

    /// Adds a choice parameter of the active scheme.
    pub fn choice(mut self, name: &str, value: &str) -> Self {
        self.params.push((
            self.scheme.clone(),
            name.into(),
            ParamValue::Choice(value.into()),
        ));
        self
    }
}

/// Everything logged about one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRow {
    pub tick: u64,
    pub t_s: f64,
    pub q: [f64; MAX_JOINTS],
    pub dq: [f64; MAX_JOINTS],
    pub fault: u32,
    pub error_norm: f64,
    pub error_px: f64,
    pub secondary_cost: f64,
    pub task_rank: u32,
    pub projector_rank: u32,
    pub active_constraints: u32,
    pub alpha: f64,
    pub lambda: f64,
    pub max_weight: f64,
    /// Joint distance to its nearest limit, fraction of the range.
    pub joint_limit_distance: [f64; MAX_JOINTS],
    /// The plant stopped a joint at a hard limit (latched since start).
    pub limit_hit: bool,
    pub visible_points: usize,
    pub n_points: usize,
    pub points_px: [[f64; 2]; MAX_POINTS],
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub converged: bool,
    pub ticks: u64,
    pub final_error_px: f64,
    pub final_error_norm: f64,
    pub limit_hit: bool,
    /// Fewest visible points seen during the run.
    pub min_visible_points: usize,
    pub fault_ticks: u64,
    pub max_weight: f64,
    pub max_alpha: f64,
}

/// A plant and a controller in lockstep.
pub struct Sim {
    pub plant: Plant,
    pub ctl: Controller,
    seq: u64,
    resp: ControlResponse,
}

/// servod's robot for `plant`: the same robot, with the plant's limits as
/// `[limits]` overrides, loaded and checked by servod's code.
pub fn servod_robot(plant: &PlantConfig) -> anyhow::Result<ConfiguredRobot> {
    let choice = RobotChoice {
        spec: plant
            .robot
            .parse()
            .map_err(|e| anyhow::anyhow!("robot: {e}"))?,
        base_link: plant.base_link.clone(),
        tip_link: plant.tip_link.clone(),
        limits: LimitsConfig {
            q_min: plant.limits.q_min.clone(),
            q_max: plant.limits.q_max.clone(),
            dq_max: plant.limits.dq_max.clone(),
        },
    };
    choice.load().map_err(|e| anyhow::anyhow!("servod: {e}"))
}

impl Sim {
    pub fn new(cfg: SimConfig) -> anyhow::Result<Self> {
        // servod configured as the plant: the same robot, with the plant's
        // limits as `[limits]` overrides (the papers narrow the Viper's and
        // widen their own models'), loaded and checked by servod's code.
        let robot = servod_robot(&cfg.plant)?;
        let mut plant = Plant::new(cfg.plant).map_err(|e| anyhow::anyhow!("plant: {e}"))?;
        plant.set_lockstep(true);
        let ccfg = ControllerConfig {
            lockstep: true,
            // The laws' dt (escape rates, blend ramp) is the plant's step.
            period_ns: (plant.period_s() * 1e9).round() as u64,
            initial_scheme: cfg.scheme.clone(),
            blend_s: cfg.blend_s,
            ..ControllerConfig::default()
        };
        let mut ctl = Controller::new(ccfg, cfg.task)?;
        ctl.set_robot(robot.code, robot.model);
        for (scheme, name, value) in &cfg.params {
            ctl.apply_param(scheme, name, value)
                .map_err(|e| anyhow::anyhow!("{scheme}.{name}: {e:?}"))?;
        }
        Ok(Self {
            plant,
            ctl,
            seq: 0,
            resp: ControlResponse::default(),
        })
    }

    /// One lockstep tick: sample, control, apply the command for one period.
    pub fn step(&mut self) -> StepRow {
        self.seq += 1;
        let seq = self.seq;
        let period_ns = (self.plant.period_s() * 1e9).round() as u64;
        let out = self.plant.sample(Stamp {
            seq,
            stamp_ns: seq * period_ns,
        });
        let cmd = *self
            .ctl
            .step(seq * period_ns, out.joint.as_ref(), out.sensor.as_ref());
        let visible = out.sensor.map_or(0, |s| s.visible_points());
        let n_points = out.sensor.map_or(0, |s| s.n_points as usize);
        self.plant.step(Some(&cmd), self.plant.period_s());
        let t = &self.ctl.telemetry;
        let max_weight = t.weights[..t.n_weights as usize]
            .iter()
            .fold(0.0f64, |m, w| m.max(*w));
        StepRow {
            tick: t.tick,
            t_s: self.plant.time_s(),
            q: self.plant.q(),
            dq: cmd.dq,
            fault: t.fault,
            error_norm: t.error_norm,
            error_px: t.error_px,
            secondary_cost: t.secondary_cost,
            task_rank: t.task_rank,
            projector_rank: t.projector_rank,
            active_constraints: t.active_constraints,
            alpha: t.alpha,
            lambda: t.lambda,
            max_weight,
            joint_limit_distance: t.joint_limit_distance,
            limit_hit: self.plant.joint_state().plant_flags & plant_flag::LIMIT_HIT != 0,
            visible_points: visible,
            n_points,
            points_px: t.points_px,
        }
    }

    /// Sends a request as servoctl would (switch, set, target…).
    pub fn request(&mut self, req: &ControlRequest) -> Result<(), String> {
        self.ctl.handle(req, &mut self.resp);
        if self.resp.code == ResponseCode::Ok.code() {
            Ok(())
        } else {
            Err(self.resp.message.to_string())
        }
    }

    pub fn switch(&mut self, scheme: &str) -> Result<(), String> {
        let mut req = ControlRequest::new(RequestCode::Switch);
        req.name = FixedText::new(scheme);
        self.request(&req)
    }

    /// Runs until converged (`error_px` below `threshold_px`, or
    /// `error_norm` below it when the task has no pixels, for `settle` ticks)
    /// or `max_ticks`, or a solver fault; `on_row` sees every tick.
    pub fn run(
        &mut self,
        max_ticks: u64,
        threshold_px: f64,
        mut on_row: impl FnMut(&StepRow),
    ) -> Outcome {
        self.run_with(max_ticks, threshold_px, true, |_, row| on_row(row))
    }

    /// `run`, with `on_tick` seeing the sim as well (the controller's
    /// telemetry of the same tick, for `SimLog`), and a solver fault ending
    /// the run only when `stop_on_solver_fault`.
    pub fn run_with(
        &mut self,
        max_ticks: u64,
        threshold_px: f64,
        stop_on_solver_fault: bool,
        mut on_tick: impl FnMut(&Sim, &StepRow),
    ) -> Outcome {
        const SETTLE: u64 = 50;
        let mut o = Outcome {
            converged: false,
            ticks: 0,
            final_error_px: f64::NAN,
            final_error_norm: f64::NAN,
            limit_hit: false,
            min_visible_points: usize::MAX,
            fault_ticks: 0,
            max_weight: 0.0,
            max_alpha: 1.0,
        };
        let mut below = 0;
        for _ in 0..max_ticks {
            let row = self.step();
            on_tick(self, &row);
            o.ticks += 1;
            o.final_error_px = row.error_px;
            o.final_error_norm = row.error_norm;
            o.limit_hit |= row.limit_hit;
            o.min_visible_points = o.min_visible_points.min(row.visible_points);
            o.fault_ticks += (row.fault != 0) as u64;
            o.max_weight = o.max_weight.max(row.max_weight);
            o.max_alpha = o.max_alpha.max(row.alpha);
            let err = if row.error_px.is_finite() {
                row.error_px
            } else {
                row.error_norm
            };
            below = if row.fault == 0 && err < threshold_px {
                below + 1
            } else {
                0
            };
            if below >= SETTLE {
                o.converged = true;
                break;
            }
            let solver_fault =
                row.fault & !(fault::NOT_ENOUGH_POINTS) != 0 && row.fault & fault::SOLVER != 0;
            if stop_on_solver_fault && solver_fault {
                break;
            }
        }
        o
    }
}
