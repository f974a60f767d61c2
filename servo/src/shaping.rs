//! Command shaping: per-joint acceleration and jerk limits on q̇.
//!
//! A vendor's velocity interface refuses a command that jumps: the Franka
//! FCI stops the arm when the commanded joint velocity, differentiated over
//! its 1 kHz cycle, exceeds the published acceleration or jerk limits. A law
//! fed with camera frames at 30 Hz (even predicted between them) or a
//! switch of scheme can ask for such a jump, so servod may shape q̇ after
//! the law and before the blend: each tick the acceleration may change by
//! at most J·dt and stay within ±A, so the velocity step of one tick is at
//! most A·dt and the change of two consecutive steps at most J·dt².
//!
//! The tracking of the law's q̇* is the time-optimal approach of a double
//! integrator with bounded jerk: the acceleration asked for is the largest
//! one that can still be ramped down to zero, with jerk J, when the velocity
//! reaches q̇* (a = sign(Δv)·√(2 J |Δv|), capped at A and at Δv/dt), then
//! bounded by the jerk around the previous acceleration. It never
//! overshoots by more than one tick's jerk step.
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | q̇*, `target` | the law's command | rad/s |
//! | q̇, `dq` | the shaped command | rad/s |
//! | q̈, `ddq` | its per-tick acceleration | rad/s² |
//! | A, `acceleration` | per-joint acceleration limit | rad/s² |
//! | J, `jerk` | per-joint jerk limit | rad/s³ |
//!
//! Allocation-free: the state is two fixed arrays.

use kinematics::MAX_DOF;

/// Franka's published FR3 joint acceleration limit, rad/s² (every joint;
/// Franka's "Robot and interface specifications", the values libfranka's
/// rate limiter uses).
pub const FRANKA_MAX_ACCELERATION: f64 = 10.0;
/// Franka's published FR3 joint jerk limit, rad/s³ (every joint).
pub const FRANKA_MAX_JERK: f64 = 5000.0;
/// Joints of a Franka arm.
pub const FRANKA_JOINTS: usize = 7;

/// Per-joint limits; joints beyond `MAX_DOF` of a smaller robot are unused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapingLimits {
    /// A, rad/s² (or m/s² for a prismatic joint), > 0.
    pub acceleration: [f64; MAX_DOF],
    /// J, rad/s³, > 0.
    pub jerk: [f64; MAX_DOF],
}

/// Why limits are refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ShapingError {
    /// A limit is not finite or not positive (`joint` from 1).
    #[error("joint {joint}: the acceleration and jerk limits must be finite and > 0")]
    NotPositive { joint: usize },
}

impl ShapingLimits {
    /// The same A and J for every joint.
    pub fn uniform(acceleration: f64, jerk: f64) -> Self {
        Self {
            acceleration: [acceleration; MAX_DOF],
            jerk: [jerk; MAX_DOF],
        }
    }

    /// Franka's published FR3 limits (A = 10 rad/s², J = 5000 rad/s³),
    /// scaled by `share` (in (0, 1]: franka-plant's own shaper keeps a
    /// margin below them).
    pub fn franka(share: f64) -> Self {
        Self::uniform(FRANKA_MAX_ACCELERATION * share, FRANKA_MAX_JERK * share)
    }

    /// Checks every limit of the first `n` joints.
    pub fn validate(&self, n: usize) -> Result<(), ShapingError> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        for i in 0..n.min(MAX_DOF) {
            if !(ok(self.acceleration[i]) && ok(self.jerk[i])) {
                return Err(ShapingError::NotPositive { joint: i + 1 });
            }
        }
        Ok(())
    }
}

/// The shaper's state: the last shaped q̇ and its acceleration.
#[derive(Debug, Clone)]
pub struct Shaper {
    limits: ShapingLimits,
    dq: [f64; MAX_DOF],
    ddq: [f64; MAX_DOF],
}

impl Shaper {
    /// At rest (q̇ = 0, q̈ = 0).
    pub fn new(limits: ShapingLimits) -> Self {
        Self {
            limits,
            dq: [0.0; MAX_DOF],
            ddq: [0.0; MAX_DOF],
        }
    }

    pub fn limits(&self) -> &ShapingLimits {
        &self.limits
    }

    /// Starts again from rest (after a fault: the arm was sent zero).
    pub fn reset(&mut self) {
        self.dq = [0.0; MAX_DOF];
        self.ddq = [0.0; MAX_DOF];
    }

    /// Replaces `dq` (the law's q̇*, entries beyond `MAX_DOF` ignored) by the
    /// shaped q̇ one tick of `dt_s` later. Returns whether a limit changed
    /// the command (for telemetry). A non-finite target or `dt_s` ≤ 0
    /// leaves the state alone and returns the held velocity.
    pub fn shape(&mut self, dq: &mut [f64], dt_s: f64) -> bool {
        let mut limited = false;
        let n = dq.len().min(MAX_DOF);
        if !(dt_s.is_finite() && dt_s > 0.0) {
            dq[..n].copy_from_slice(&self.dq[..n]);
            return true;
        }
        for (i, d) in dq.iter_mut().enumerate().take(n) {
            let target = *d;
            if !target.is_finite() {
                *d = self.dq[i];
                limited = true;
                continue;
            }
            let (a_max, j_max) = (self.limits.acceleration[i], self.limits.jerk[i]);
            let a = self.next_acceleration(i, target, a_max, j_max, dt_s);
            let v = self.dq[i] + a * dt_s;
            limited |= (v - target).abs() > 1e-12;
            self.ddq[i] = a;
            self.dq[i] = v;
            *d = v;
        }
        limited
    }

    /// The acceleration of joint `i` this tick (see the module docs).
    fn next_acceleration(&self, i: usize, target: f64, a_max: f64, j_max: f64, dt: f64) -> f64 {
        let dv = target - self.dq[i];
        // The velocity gained while the acceleration ramps from a to 0 at
        // J is a²/(2J): asking for more would overshoot q̇*.
        let braking = (2.0 * j_max * dv.abs()).sqrt().min(a_max);
        let wanted = (dv / dt).clamp(-braking, braking);
        let a0 = self.ddq[i];
        wanted
            .clamp(a0 - j_max * dt, a0 + j_max * dt)
            .clamp(-a_max, a_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    /// Shapes `targets` (one per tick, joint 0); returns the velocities.
    fn run(limits: ShapingLimits, targets: impl Iterator<Item = f64>) -> Vec<f64> {
        let mut s = Shaper::new(limits);
        targets
            .map(|t| {
                let mut dq = [t];
                s.shape(&mut dq, DT);
                dq[0]
            })
            .collect()
    }

    #[test]
    fn a_velocity_step_becomes_a_ramp_within_the_acceleration_and_jerk_limits() {
        let l = ShapingLimits::franka(1.0);
        let v = run(l, std::iter::repeat_n(0.5, 400));
        let (a, j) = (l.acceleration[0], l.jerk[0]);
        let mut prev = (0.0, 0.0);
        for (k, &x) in v.iter().enumerate() {
            let step = x - prev.0;
            assert!(step.abs() <= a * DT + 1e-12, "tick {k}: step {step} > A·dt");
            assert!(
                (step - prev.1).abs() <= j * DT * DT + 1e-12,
                "tick {k}: step change {} > J·dt²",
                step - prev.1
            );
            prev = (x, step);
        }
        assert!(
            (v[v.len() - 1] - 0.5).abs() < 1e-9,
            "reaches the target: {}",
            v[v.len() - 1]
        );
        let overshoot = v.iter().cloned().fold(f64::MIN, f64::max) - 0.5;
        assert!(overshoot <= j * DT * DT * DT, "no overshoot: {overshoot}");
    }

    #[test]
    fn a_command_within_the_limits_passes_unchanged_and_is_not_flagged() {
        let mut s = Shaper::new(ShapingLimits::franka(1.0));
        let mut flagged = false;
        for k in 0..100 {
            let t = 1e-3 * (k as f64 * DT * 2.0 * std::f64::consts::PI).sin();
            let mut dq = [t];
            flagged |= s.shape(&mut dq, DT);
            assert!((dq[0] - t).abs() < 1e-12, "tick {k}: {} ≠ {t}", dq[0]);
        }
        assert!(!flagged, "a smooth command is not limited");
    }

    #[test]
    fn non_positive_limits_are_refused_naming_the_joint() {
        let mut l = ShapingLimits::franka(1.0);
        l.jerk[2] = 0.0;
        assert_eq!(l.validate(7), Err(ShapingError::NotPositive { joint: 3 }));
        assert_eq!(l.validate(2), Ok(()), "joint 3 unused by a 2-joint robot");
    }

    #[test]
    fn a_non_finite_target_holds_the_last_velocity() {
        let mut s = Shaper::new(ShapingLimits::uniform(1.0, 1000.0));
        let mut dq = [0.5];
        s.shape(&mut dq, DT);
        let held = dq[0];
        let mut bad = [f64::NAN];
        assert!(s.shape(&mut bad, DT), "flagged");
        assert_eq!(bad[0], held, "the previous velocity is held");
    }
}
