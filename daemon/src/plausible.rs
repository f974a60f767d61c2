//! Plausibility of finite samples, after `validate` (which checks versions,
//! codes, counts and finiteness): what a well-formed sample may still get
//! wrong, each named by its own fault bit so that an operator sees the cause.
//!
//! - `model-mismatch`: `n_joints` differs from the robot model the sample
//!   names, or its hard limits are wider than the model's (limits of ±1e308
//!   would disable every limit-distance cost; narrower ones are allowed);
//! - `joints-implausible`: q beyond the model's limits by more than
//!   [`Q_MARGIN_FRACTION`] of the joint's range (the plant stops at a limit);
//! - `target-implausible`: target model points, point depths or the target
//!   pose beyond [`MAX_SCENE_M`];
//! - `out-of-order`: a seq or a stamp older than the previous sample's;
//! - `plant-watchdog`: the plant's watchdog stopped the arm, so servod
//!   commands zero until the plant applies its commands again, then ramps;
//! - `foreign-command`: the plant applied a command servod never sent.
//!   `applied_command_seq = 0` means the plant applies no command now
//!   (before the first, during its own watchdog stop, while stopped): never
//!   foreign, and not a change, so a plant resuming servod's commands after
//!   a watchdog stop is not one either.
//!
//! No allocation, no clock: the controller calls [`Plausibility::check`]
//! once per tick.

use kinematics::Robot;
use shm_types::{fault, plant_flag, JointState, SensorSample};

/// How far q may be outside the model's limits, as a fraction of the
/// joint's range, before the sample is implausible.
pub const Q_MARGIN_FRACTION: f64 = 0.05;

/// Largest coordinate of any target point, depth or pose, m.
pub const MAX_SCENE_M: f64 = 100.0;

/// Smallest depth of a desired target pose in front of the camera, m: the
/// desired features are X/Z, Y/Z, so a target 1e-300 m away is infinite.
pub const MIN_TARGET_DEPTH_M: f64 = 0.01;

/// Tolerance on the plant's limits against the model's (rad or m).
pub const LIMIT_TOLERANCE: f64 = 1e-6;

/// Ticks a `foreign-command` fault stays set after the last sighting (so
/// status, polled a few times a second, sees it).
pub const FOREIGN_HOLD_TICKS: u64 = 500;

/// A command seq older than this many ticks of servod's own cannot be the
/// one the plant applies now: the plant's watchdog (10 ms) is far shorter.
pub const OWN_SEQ_WINDOW: u64 = 100;

/// What the check remembers between ticks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Plausibility {
    last_joint: Option<(u64, u64)>,
    last_sensor: Option<(u64, u64)>,
    last_applied: Option<u64>,
    foreign_until: Option<u64>,
}

impl Plausibility {
    /// Fault bits of the pair against `robot` (the model the joint sample
    /// names). `last_sent` is the seq of servod's last published command
    /// (`None` before the first), `tick` the current tick.
    pub fn check(
        &mut self,
        j: &JointState,
        s: &SensorSample,
        robot: &dyn Robot,
        last_sent: Option<u64>,
        tick: u64,
    ) -> u32 {
        let mut bits = joints_against_model(j, robot) | target(s);
        bits |= backwards(&mut self.last_joint, j.seq, j.stamp_ns);
        bits |= backwards(&mut self.last_sensor, s.seq, s.stamp_ns);
        if j.plant_flags & plant_flag::WATCHDOG != 0 {
            bits |= fault::PLANT_WATCHDOG;
        }
        if self.foreign(j.applied_command_seq, last_sent) {
            self.foreign_until = Some(tick + FOREIGN_HOLD_TICKS);
        }
        if self.foreign_until.is_some_and(|t| tick <= t) {
            bits |= fault::FOREIGN_COMMAND;
        }
        bits
    }

    /// True when the applied seq changed to one servod did not send: newer
    /// than its last command, or older than any it could still have applied.
    /// 0 is "none applied" (see the module docs).
    fn foreign(&mut self, applied: u64, last_sent: Option<u64>) -> bool {
        if applied == 0 {
            return false;
        }
        let changed = self.last_applied.is_some_and(|a| a != applied);
        self.last_applied = Some(applied);
        let Some(sent) = last_sent else {
            return false;
        };
        changed && (applied > sent || applied.saturating_add(OWN_SEQ_WINDOW) < sent)
    }
}

/// `model-mismatch` and `joints-implausible`.
fn joints_against_model(j: &JointState, robot: &dyn Robot) -> u32 {
    let n = robot.dof();
    if j.n_joints as usize != n {
        return fault::MODEL_MISMATCH;
    }
    let (q_min, q_max) = (robot.q_min(), robot.q_max());
    let mut bits = 0;
    for i in 0..n {
        // A plant may narrow the model's limits (its configuration allows
        // it), never widen them.
        if j.q_min[i] < q_min[i] - LIMIT_TOLERANCE || j.q_max[i] > q_max[i] + LIMIT_TOLERANCE {
            bits |= fault::MODEL_MISMATCH;
        }
        let margin = Q_MARGIN_FRACTION * (q_max[i] - q_min[i]);
        if j.q[i] < q_min[i] - margin || j.q[i] > q_max[i] + margin {
            bits |= fault::JOINTS_IMPLAUSIBLE;
        }
    }
    bits
}

/// `target-implausible`: any model point, depth or pose coordinate beyond
/// [`MAX_SCENE_M`].
fn target(s: &SensorSample) -> u32 {
    let n = (s.n_points as usize).min(s.o_p_points_m.len());
    let far = |v: f64| v.abs() > MAX_SCENE_M;
    let points = s.o_p_points_m[..n].iter().flatten().any(|v| far(*v));
    let depths = s.points().iter().any(|p| far(p.z_m));
    let pose = s.c_t_o_m.iter().any(|v| far(*v));
    if points || depths || pose {
        fault::TARGET_IMPLAUSIBLE
    } else {
        0
    }
}

/// `out-of-order` when (seq, stamp) went backwards; remembers the new pair
/// either way, so a restarted plant is trusted again from its next sample.
fn backwards(last: &mut Option<(u64, u64)>, seq: u64, stamp_ns: u64) -> u32 {
    let back = last.is_some_and(|(s, t)| seq < s || stamp_ns < t);
    *last = Some((seq, stamp_ns));
    if back {
        fault::OUT_OF_ORDER
    } else {
        0
    }
}
