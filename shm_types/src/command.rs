//! `JointVelocityCommand`: what the daemon asks the plant to do.

use crate::{all_finite, MalformedSample, FORMAT_VERSION, MAX_JOINTS};
use iceoryx2::prelude::ZeroCopySend;

/// Joint velocity command published by the daemon on `<ns>/joint_velocity`.
/// It echoes the seq and stamps of the samples it was computed from, so the
/// plant can measure end-to-end latency and, in lockstep, match it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::JointVelocityCommand")]
pub struct JointVelocityCommand {
    pub format_version: u32,
    /// Fault bits of the daemon when it computed this command (0 = healthy).
    pub fault: u32,
    pub seq: u64,
    /// Monotonic clock when the command was published, ns.
    pub stamp_ns: u64,
    /// Daemon tick index.
    pub tick: u64,
    /// Joint velocities (rad/s or m/s).
    pub dq: [f64; MAX_JOINTS],
    pub joint_seq: u64,
    pub joint_stamp_ns: u64,
    pub sensor_seq: u64,
    pub sensor_stamp_ns: u64,
}

impl Default for JointVelocityCommand {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            fault: 0,
            seq: 0,
            stamp_ns: 0,
            tick: 0,
            dq: [0.0; MAX_JOINTS],
            joint_seq: 0,
            joint_stamp_ns: 0,
            sensor_seq: 0,
            sensor_stamp_ns: 0,
        }
    }
}

impl JointVelocityCommand {
    pub fn validate(&self) -> Result<(), MalformedSample> {
        if self.format_version != FORMAT_VERSION {
            return Err(MalformedSample::FormatVersion(self.format_version));
        }
        if !all_finite(&self.dq) {
            return Err(MalformedSample::NonFinite("dq"));
        }
        Ok(())
    }
}
