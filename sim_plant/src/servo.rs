//! Servo emulation primitives, as a joint velocity controller behaves:
//! uniform velocity saturation (direction kept) and integration that never
//! crosses a hard joint limit. Pure functions on fixed arrays; no allocation.

use kinematics::MAX_DOF;
use shm_types::limit;

/// Joint limits and maximum speeds of the joints in use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Number of joints in use (entries beyond it are ignored).
    pub dof: usize,
    /// Lower hard limits, rad or m.
    pub q_min: [f64; MAX_DOF],
    /// Upper hard limits, rad or m.
    pub q_max: [f64; MAX_DOF],
    /// Maximum speeds, rad/s or m/s (> 0).
    pub dq_max: [f64; MAX_DOF],
}

/// Relative tolerance under which a saturated joint counts as "at its maximum".
const AT_MAX_TOLERANCE: f64 = 1e-9;

/// Scales `dq` uniformly by min_i(q̇max_i / |q̇_i|) when any joint exceeds its
/// maximum, so the direction of motion is kept, and sets `limit::SATURATED`
/// in `flags` for the joints that end up at their maximum. Returns the scale
/// (1 when nothing was saturated).
pub fn saturate(dq: &mut [f64; MAX_DOF], lim: &JointLimits, flags: &mut [u8; MAX_DOF]) -> f64 {
    let n = lim.dof.min(MAX_DOF);
    let mut scale: f64 = 1.0;
    for (v, max) in dq.iter().zip(&lim.dq_max).take(n) {
        if v.abs() > *max {
            scale = scale.min(max / v.abs());
        }
    }
    for f in flags.iter_mut() {
        *f &= !limit::SATURATED;
    }
    if scale >= 1.0 {
        return 1.0;
    }
    for i in 0..n {
        dq[i] *= scale;
        if dq[i].abs() >= lim.dq_max[i] * (1.0 - AT_MAX_TOLERANCE) {
            flags[i] |= limit::SATURATED;
        }
    }
    scale
}

/// Integrates q += q̇ dt joint by joint. A joint that would cross a hard
/// limit stops exactly on it, its applied velocity becomes zero and it gets
/// `AT_LOWER` / `AT_UPPER`. Returns true when a joint is at a limit.
pub fn integrate(
    q: &mut [f64; MAX_DOF],
    dq: &mut [f64; MAX_DOF],
    dt_s: f64,
    lim: &JointLimits,
    flags: &mut [u8; MAX_DOF],
) -> bool {
    let n = lim.dof.min(MAX_DOF);
    let mut at_limit = false;
    for i in 0..n {
        flags[i] &= !(limit::AT_LOWER | limit::AT_UPPER);
        let next = q[i] + dq[i] * dt_s;
        if next <= lim.q_min[i] {
            q[i] = lim.q_min[i];
            dq[i] = 0.0;
            flags[i] |= limit::AT_LOWER;
            at_limit = true;
        } else if next >= lim.q_max[i] {
            q[i] = lim.q_max[i];
            dq[i] = 0.0;
            flags[i] |= limit::AT_UPPER;
            at_limit = true;
        } else {
            q[i] = next;
        }
    }
    for i in n..MAX_DOF {
        q[i] = 0.0;
        dq[i] = 0.0;
        flags[i] = 0;
    }
    at_limit
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> JointLimits {
        JointLimits {
            dof: 3,
            q_min: [-1.0; MAX_DOF],
            q_max: [1.0; MAX_DOF],
            dq_max: [1.0, 2.0, 0.5, 1.0, 1.0, 1.0, 0.0],
        }
    }

    #[test]
    fn saturation_keeps_the_direction_and_respects_every_maximum() {
        let lim = limits();
        let mut dq = [4.0, -2.0, 1.0, 9.0, 9.0, 9.0, 9.0];
        let before = dq;
        let mut flags = [0; MAX_DOF];
        let s = saturate(&mut dq, &lim, &mut flags);
        assert!(
            (s - 0.25).abs() < 1e-12,
            "joint 1 (4 > 1) sets the scale 1/4, got {s}"
        );
        for i in 0..3 {
            assert!(
                dq[i].abs() <= lim.dq_max[i] + 1e-12,
                "joint {i} within its maximum"
            );
            assert!(
                (dq[i] - s * before[i]).abs() < 1e-12,
                "joint {i} scaled uniformly"
            );
        }
        assert_eq!(
            flags[0] & limit::SATURATED,
            limit::SATURATED,
            "joint 1 is at its maximum"
        );
        assert_eq!(
            flags[1] & limit::SATURATED,
            0,
            "joint 2 is below its maximum"
        );
        assert_eq!(flags[3], 0, "unused joints carry no flag");
    }

    #[test]
    fn velocities_within_their_maxima_are_untouched() {
        let lim = limits();
        let mut dq = [0.5, -1.0, 0.5, 0.0, 0.0, 0.0, 0.0];
        let mut flags = [limit::SATURATED; MAX_DOF];
        let s = saturate(&mut dq, &lim, &mut flags);
        assert_eq!(s, 1.0, "no saturation below the maxima");
        assert_eq!(
            dq,
            [0.5, -1.0, 0.5, 0.0, 0.0, 0.0, 0.0],
            "command unchanged"
        );
        assert!(
            flags.iter().all(|f| f & limit::SATURATED == 0),
            "old SATURATED flags cleared"
        );
    }

    #[test]
    fn integration_stops_a_joint_exactly_on_its_limit() {
        let lim = limits();
        let mut q = [0.95, -0.95, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut dq = [1.0, -1.0, 0.1, 0.0, 0.0, 0.0, 0.0];
        let mut flags = [0; MAX_DOF];
        let hit = integrate(&mut q, &mut dq, 0.1, &lim, &mut flags);
        assert!(hit, "two joints reach a limit");
        assert_eq!(q[0], 1.0, "joint 1 stops on q_max");
        assert_eq!(q[1], -1.0, "joint 2 stops on q_min");
        assert_eq!(
            (dq[0], dq[1]),
            (0.0, 0.0),
            "stopped joints report zero velocity"
        );
        assert_eq!(flags[0], limit::AT_UPPER, "joint 1 flagged at upper");
        assert_eq!(flags[1], limit::AT_LOWER, "joint 2 flagged at lower");
        assert!((q[2] - 0.01).abs() < 1e-12, "joint 3 integrates freely");
    }
}
