//! The arm's limits and the share of them franka-plant uses.
//!
//! Published FR3 joint limits (Franka's "Robot and interface
//! specifications" for the FR3, the values libfranka's rate limiter uses):
//! velocity 2.62 rad/s for joints 1–4, 5.26, 4.18, 5.26 rad/s for joints
//! 5–7; acceleration 10 rad/s² and jerk 5000 rad/s³ for every joint. The
//! FCI also bounds the velocity by the distance to the position limits (the
//! `position_based_velocity_limits` of the URDF the robot serves), which
//! franka-rs evaluates (`Robot::upper_joint_velocity_limits`).
//!
//! franka-plant shapes its commands to a fraction of these (defaults:
//! half the velocity, half the acceleration, a fifth of the jerk), so that
//! the robot's own checks, which differentiate the commanded signal over the
//! cycles they observe, have margin.

/// Number of joints of a Franka arm.
pub const N: usize = 7;

/// Franka's published FR3 maximum joint velocities, rad/s.
pub const FR3_MAX_VELOCITY: [f64; N] = [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26];
/// Franka's published FR3 maximum joint acceleration, rad/s² (every joint).
pub const FR3_MAX_ACCELERATION: f64 = 10.0;
/// Franka's published FR3 maximum joint jerk, rad/s³ (every joint).
pub const FR3_MAX_JERK: f64 = 5000.0;

/// Default share of the published velocity limits.
pub const DEFAULT_VELOCITY_SCALE: f64 = 0.5;
/// Default share of the published acceleration limit.
pub const DEFAULT_ACCELERATION_SCALE: f64 = 0.5;
/// Default share of the published jerk limit.
pub const DEFAULT_JERK_SCALE: f64 = 0.2;
/// Default time constant of the shaper's approach, s (≥ A/J).
pub const DEFAULT_TAU_S: f64 = 0.02;
/// Distance to a position limit at which a joint is stopped, rad.
pub const POSITION_MARGIN_RAD: f64 = 0.02;

/// The limits the shaper holds the written command to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// rad/s.
    pub velocity: [f64; N],
    /// rad/s².
    pub acceleration: [f64; N],
    /// rad/s³.
    pub jerk: [f64; N],
    /// Time constant of the approach, s.
    pub tau_s: f64,
    /// Hard position limits, rad (those of the robot's URDF).
    pub q_min: [f64; N],
    pub q_max: [f64; N],
}

impl Limits {
    /// The published FR3 limits scaled by the defaults, with libfranka's
    /// FR3 position limits.
    pub fn fr3() -> Self {
        Self::scaled(
            DEFAULT_VELOCITY_SCALE,
            DEFAULT_ACCELERATION_SCALE,
            DEFAULT_JERK_SCALE,
        )
    }

    /// The published FR3 limits scaled by the given shares (each in (0, 1]).
    pub fn scaled(velocity: f64, acceleration: f64, jerk: f64) -> Self {
        let (q_min, q_max) = franka::rate_limiting::JOINT_POSITION_LIMITS;
        let acc = FR3_MAX_ACCELERATION * acceleration;
        let jrk = FR3_MAX_JERK * jerk;
        Self {
            velocity: FR3_MAX_VELOCITY.map(|v| v * velocity),
            acceleration: [acc; N],
            jerk: [jrk; N],
            tau_s: DEFAULT_TAU_S.max(acc / jrk),
            q_min,
            q_max,
        }
    }

    /// Checks the shares and the time constant.
    pub fn validate(&self) -> Result<(), String> {
        #[allow(clippy::needless_range_loop)] // five arrays, one joint index
        for i in 0..N {
            let ok = |v: f64, max: f64| v.is_finite() && v > 0.0 && v <= max;
            if !ok(self.velocity[i], FR3_MAX_VELOCITY[i])
                || !ok(self.acceleration[i], FR3_MAX_ACCELERATION)
                || !ok(self.jerk[i], FR3_MAX_JERK)
            {
                return Err(format!(
                    "joint {}: limits must be in (0, the published FR3 limit]",
                    i + 1
                ));
            }
            if self.q_min[i] >= self.q_max[i] {
                return Err(format!("joint {}: q_min ≥ q_max", i + 1));
            }
        }
        let need = self.acceleration[0] / self.jerk[0];
        if self.tau_s < need {
            return Err(format!("tau {} s below A/J = {need} s", self.tau_s));
        }
        Ok(())
    }

    /// The velocity envelope at `q`: the robot's position-based limits
    /// (`robot_lower`, `robot_upper`), our velocity share, and a braking
    /// envelope sqrt(A (q_max − margin − q)) that reaches zero
    /// `POSITION_MARGIN_RAD` before each position limit (half the shaper's
    /// acceleration: the jerk-limited shaper needs margin to brake).
    pub fn envelope(
        &self,
        q: &[f64; N],
        robot_lower: &[f64; N],
        robot_upper: &[f64; N],
    ) -> ([f64; N], [f64; N]) {
        let mut lo = [0.0; N];
        let mut hi = [0.0; N];
        for i in 0..N {
            let room_up = (self.q_max[i] - POSITION_MARGIN_RAD - q[i]).max(0.0);
            let room_down = (q[i] - self.q_min[i] - POSITION_MARGIN_RAD).max(0.0);
            let brake = self.acceleration[i];
            let up = (brake * room_up).sqrt().min(self.velocity[i]);
            let down = (brake * room_down).sqrt().min(self.velocity[i]);
            hi[i] = up.min(robot_upper[i].max(0.0));
            lo[i] = -down.min((-robot_lower[i]).max(0.0));
        }
        (lo, hi)
    }

    /// Position limits from the robot's URDF (joints `joint1..7` between
    /// `link0` and `link8`), replacing libfranka's defaults.
    pub fn with_urdf_positions(mut self, robot: &kinematics::UrdfRobot) -> Self {
        self.q_min.copy_from_slice(&robot.q_min[..N]);
        self.q_max.copy_from_slice(&robot.q_max[..N]);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_within_the_published_limits() {
        let l = Limits::fr3();
        l.validate().expect("defaults are valid");
        assert_eq!(l.acceleration[0], 5.0);
        assert_eq!(l.jerk[0], 1000.0);
        assert!(Limits::scaled(1.5, 0.5, 0.2).validate().is_err());
    }

    #[test]
    fn the_envelope_closes_at_the_position_margin() {
        let l = Limits::fr3();
        let open = ([-10.0; N], [10.0; N]);
        let mut q = [0.0; N];
        q[5] = 2.0;
        q[3] = -1.5;
        let (lo, hi) = l.envelope(&q, &open.0, &open.1);
        assert_eq!(hi[0], l.velocity[0], "far from the limits: the share");
        let mut at = q;
        at[0] = l.q_max[0] - POSITION_MARGIN_RAD;
        let (lo2, hi2) = l.envelope(&at, &open.0, &open.1);
        assert_eq!(hi2[0], 0.0, "no motion towards the limit at the margin");
        assert!(lo2[0] < 0.0, "motion away from it stays allowed");
        assert!(lo[0] < 0.0 && hi[0] > 0.0);
        let robot_hi = [0.05; N];
        let (_, hi3) = l.envelope(&q, &open.0, &robot_hi);
        assert_eq!(hi3[1], 0.05, "the robot's envelope wins when tighter");
    }
}
