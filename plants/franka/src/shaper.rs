//! The command shaper: what franka-plant writes to the FCI each cycle is
//! never servod's command itself but a velocity that follows it with bounded
//! acceleration and jerk, so that no step reaches the robot (the FCI aborts a
//! motion on a velocity, acceleration or jerk discontinuity).
//!
//! Per joint, with e = v* − v (v* the target velocity, already clamped to
//! the position-dependent velocity envelope):
//!
//! - desired acceleration a* = clamp(e / τ, ±A): a first-order approach of
//!   the target with time constant τ, at most A;
//! - jerk j = clamp((a* − a) / Δt, ±J), then a ← a + j Δt, v ← v + a Δt.
//!
//! On the curve a = e/τ the jerk is −a/τ, within J whenever τ ≥ A/J, so the
//! jerk limit only acts while the acceleration builds up or reverses; the
//! approach has no overshoot in continuous time. Δt is the period the robot
//! reports (1 ms, more after a lost cycle), so the written sequence keeps
//! its acceleration across a gap, as the FCI's own extrapolation does.

use crate::limits::{Limits, N};

/// Shaper state: the last velocity and acceleration written.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaper {
    pub v: [f64; N],
    pub a: [f64; N],
}

/// What one step did, for the joint state's flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepFlags {
    /// The target of this joint was clamped to its velocity envelope.
    pub saturated: [bool; N],
}

impl Shaper {
    /// Starts from the robot's own commanded velocity and acceleration
    /// (`dq_d`, `ddq_d`), so that the first written command continues them.
    pub fn start(dq_d: [f64; N], ddq_d: [f64; N]) -> Self {
        Self { v: dq_d, a: ddq_d }
    }

    /// One cycle towards `target` (rad/s) with the envelope `[lower, upper]`
    /// (rad/s, lower ≤ 0 ≤ upper) and period `dt_s`. A non-finite target
    /// counts as zero (never written).
    pub fn step(
        &mut self,
        target: &[f64; N],
        lower: &[f64; N],
        upper: &[f64; N],
        limits: &Limits,
        dt_s: f64,
    ) -> StepFlags {
        let mut flags = StepFlags::default();
        for i in 0..N {
            let want = if target[i].is_finite() {
                target[i]
            } else {
                0.0
            };
            let clamped = want.clamp(lower[i], upper[i]);
            flags.saturated[i] = clamped != want;
            let (acc, jerk) = (limits.acceleration[i], limits.jerk[i]);
            let a_star = ((clamped - self.v[i]) / limits.tau_s).clamp(-acc, acc);
            let j = ((a_star - self.a[i]) / dt_s).clamp(-jerk, jerk);
            self.a[i] += j * dt_s;
            self.v[i] += self.a[i] * dt_s;
        }
        flags
    }

    /// True when every joint is at rest (velocity and acceleration below
    /// `eps` and `eps`·1000 /s).
    pub fn at_rest(&self, eps: f64) -> bool {
        self.v.iter().all(|v| v.abs() < eps) && self.a.iter().all(|a| a.abs() < eps * 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    fn open() -> ([f64; N], [f64; N]) {
        ([-10.0; N], [10.0; N])
    }

    /// Runs `steps` cycles towards `target`; returns (v, a, jerk) per cycle
    /// from backward differences of the written velocities, as the FCI
    /// judges them.
    fn run(s: &mut Shaper, target: [f64; N], steps: usize, l: &Limits) -> Vec<(f64, f64, f64)> {
        let (lo, hi) = open();
        let mut out = Vec::new();
        let (mut v_prev, mut a_prev) = (s.v[0], s.a[0]);
        for _ in 0..steps {
            s.step(&target, &lo, &hi, l, DT);
            let a = (s.v[0] - v_prev) / DT;
            out.push((s.v[0], a, (a - a_prev) / DT));
            v_prev = s.v[0];
            a_prev = a;
        }
        out
    }

    #[test]
    fn a_velocity_step_is_followed_within_the_acceleration_and_jerk_limits() {
        let l = Limits::fr3();
        let mut s = Shaper::default();
        let trace = run(&mut s, [1.0; N], 2000, &l);
        let max_a = trace.iter().map(|t| t.1.abs()).fold(0.0, f64::max);
        let max_j = trace.iter().map(|t| t.2.abs()).fold(0.0, f64::max);
        assert!(
            max_a <= l.acceleration[0] * 1.0001,
            "acceleration {max_a} within {}",
            l.acceleration[0]
        );
        assert!(
            max_j <= l.jerk[0] * 1.0001,
            "jerk {max_j} within {}",
            l.jerk[0]
        );
        assert!(
            (s.v[0] - 1.0).abs() < 1e-6,
            "the target is reached: {}",
            s.v[0]
        );
        let overshoot = trace.iter().map(|t| t.0).fold(0.0, f64::max) - 1.0;
        assert!(overshoot < 1e-3, "no overshoot to speak of: {overshoot}");
    }

    #[test]
    fn a_reversal_and_a_stop_stay_within_the_limits_and_end_at_rest() {
        let l = Limits::fr3();
        let mut s = Shaper::default();
        run(&mut s, [0.8; N], 500, &l);
        let rev = run(&mut s, [-0.8; N], 1500, &l);
        let stop = run(&mut s, [0.0; N], 1500, &l);
        for (v, a, j) in rev.iter().chain(stop.iter()) {
            assert!(v.is_finite() && a.abs() <= l.acceleration[0] * 1.0001);
            assert!(j.abs() <= l.jerk[0] * 1.0001, "jerk {j}");
        }
        assert!(s.at_rest(1e-6), "at rest after the stop: {s:?}");
    }

    #[test]
    fn the_envelope_clamps_the_target_and_is_flagged_and_nan_counts_as_zero() {
        let l = Limits::fr3();
        let mut s = Shaper::default();
        let (lo, mut hi) = open();
        hi[2] = 0.1;
        let mut target = [0.5; N];
        target[4] = f64::NAN;
        let mut flags = StepFlags::default();
        for _ in 0..3000 {
            flags = s.step(&target, &lo, &hi, &l, DT);
        }
        assert!(flags.saturated[2] && !flags.saturated[0], "{flags:?}");
        assert!(
            (s.v[2] - 0.1).abs() < 1e-6,
            "held at the envelope: {}",
            s.v[2]
        );
        assert!(s.v[4].abs() < 1e-12, "NaN target → zero: {}", s.v[4]);
        assert!((s.v[0] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn starting_from_the_robots_motion_continues_it_without_a_step() {
        let l = Limits::fr3();
        let mut s = Shaper::start([0.3; N], [0.0; N]);
        let (lo, hi) = open();
        s.step(&[0.3; N], &lo, &hi, &l, DT);
        assert!((s.v[0] - 0.3).abs() < 1e-12, "no jump: {}", s.v[0]);
    }
}
