//! servod's commands as the FCI loop sees them: the newest valid one, and
//! the watchdog that replaces it by zero when none is fresh.
//!
//! A command is taken when its `format_version` is right and its `dq` is
//! finite (a fault from servod comes with `dq = 0` and is taken as such);
//! anything else is counted and ignored, and the watchdog then brings the
//! arm to rest. Freshness is the command's arrival on this plant's clock
//! (not servod's stamp), so a daemon that stops publishing, or publishes
//! only refused commands, stops the arm after `watchdog_ns`.

use crate::limits::N;
use shm_types::JointVelocityCommand;

/// Default watchdog of franka-plant, ms: no valid command for longer → the
/// target velocity is zero (reached with the shaper's limits).
pub const DEFAULT_WATCHDOG_MS: f64 = 10.0;

/// The newest valid command and its arrival.
#[derive(Debug, Clone, Copy, Default)]
pub struct CommandSlot {
    newest: Option<(JointVelocityCommand, u64)>,
    /// Commands refused (version, non-finite).
    pub refused: u64,
    /// Valid commands taken.
    pub taken: u64,
}

/// What the loop commands this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Target joint velocities, rad/s (zero when the watchdog fired).
    pub dq: [f64; N],
    /// The seq of the command in use (0: none).
    pub seq: u64,
    /// The joint sample that command answered (its seq and stamp).
    pub joint_seq: u64,
    pub joint_stamp_ns: u64,
    /// No valid command within the watchdog.
    pub watchdog: bool,
}

impl CommandSlot {
    /// Offers one received command (arrival `now_ns`, in arrival order);
    /// keeps it when valid. A restarted servod numbers from 1 again, so
    /// arrival order, not seq, decides which is newest.
    pub fn offer(&mut self, cmd: &JointVelocityCommand, now_ns: u64) {
        if cmd.validate().is_err() {
            self.refused += 1;
            return;
        }
        self.taken += 1;
        self.newest = Some((*cmd, now_ns));
    }

    /// Forgets the held command (a new motion starts from zero).
    pub fn clear(&mut self) {
        self.newest = None;
    }

    /// The target at `now_ns` with watchdog `watchdog_ns`.
    pub fn target(&self, now_ns: u64, watchdog_ns: u64) -> Target {
        match &self.newest {
            Some((cmd, at)) if now_ns.saturating_sub(*at) <= watchdog_ns => Target {
                dq: std::array::from_fn(|i| cmd.dq[i]),
                seq: cmd.seq,
                joint_seq: cmd.joint_seq,
                joint_stamp_ns: cmd.joint_stamp_ns,
                watchdog: false,
            },
            _ => Target {
                dq: [0.0; N],
                seq: 0,
                joint_seq: 0,
                joint_stamp_ns: 0,
                watchdog: true,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: u64, dq: f64) -> JointVelocityCommand {
        let mut c = JointVelocityCommand {
            seq,
            stamp_ns: seq,
            ..Default::default()
        };
        c.dq[..N].fill(dq);
        c
    }

    #[test]
    fn the_newest_valid_command_is_used_until_the_watchdog() {
        let mut s = CommandSlot::default();
        assert!(s.target(0, 10).watchdog, "no command yet: watchdog");
        s.offer(&cmd(1, 0.2), 100);
        s.offer(&cmd(2, 0.3), 101);
        let t = s.target(105, 10);
        assert!(!t.watchdog && t.seq == 2 && t.dq[0] == 0.3, "{t:?}");
        let late = s.target(112, 10);
        assert!(
            late.watchdog && late.dq == [0.0; N],
            "stale → zero: {late:?}"
        );
    }

    #[test]
    fn non_finite_and_foreign_versions_are_refused_and_counted() {
        let mut s = CommandSlot::default();
        s.offer(&cmd(1, 0.2), 100);
        s.offer(&cmd(2, f64::NAN), 101);
        let mut v = cmd(3, 0.5);
        v.format_version = 99;
        s.offer(&v, 102);
        assert_eq!(s.refused, 2);
        let t = s.target(103, 10);
        assert_eq!((t.seq, t.dq[0]), (1, 0.2), "the valid one stays");
        assert!(
            s.target(111, 10).watchdog,
            "refused commands do not feed the watchdog"
        );
    }
}
