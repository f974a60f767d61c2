//! `JointState`: the plant's joint positions and velocities, every period.

use crate::{
    all_finite, MalformedSample, PlantState, RobotCode, FORMAT_VERSION, LIMIT_FLAGS_PAD, MAX_JOINTS,
};
use iceoryx2::prelude::ZeroCopySend;

/// Joint state published by the plant on `<ns>/joint_state`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::JointState")]
pub struct JointState {
    pub format_version: u32,
    /// `RobotCode` of the robot model.
    pub robot: u32,
    pub seq: u64,
    /// Monotonic clock (CLOCK_MONOTONIC) when the sample was taken, ns.
    pub stamp_ns: u64,
    /// Simulated time since the plant started, ns (lockstep: steps × period).
    pub sim_time_ns: u64,
    /// Number of joints in use (≤ `MAX_JOINTS`).
    pub n_joints: u32,
    /// `PlantState` code.
    pub plant_state: u32,
    /// `plant_flag` bits.
    pub plant_flags: u32,
    /// `limit` bits per joint.
    pub limit_flags: [u8; MAX_JOINTS],
    pub _pad: [u8; LIMIT_FLAGS_PAD],
    /// Padding to `q`, the next 8-byte field (write zero).
    pub _pad2: u32,
    /// Joint positions (rad for revolute joints, m for prismatic ones).
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities actually applied (rad/s or m/s).
    pub dq: [f64; MAX_JOINTS],
    /// Lower hard limits (rad or m).
    pub q_min: [f64; MAX_JOINTS],
    /// Upper hard limits (rad or m).
    pub q_max: [f64; MAX_JOINTS],
    /// Seq of the last command the plant applied.
    pub applied_command_seq: u64,
}

impl Default for JointState {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            robot: RobotCode::ViperS850.code(),
            seq: 0,
            stamp_ns: 0,
            sim_time_ns: 0,
            n_joints: MAX_JOINTS as u32,
            plant_state: PlantState::Stopped.code(),
            plant_flags: 0,
            limit_flags: [0; MAX_JOINTS],
            _pad: [0; LIMIT_FLAGS_PAD],
            _pad2: 0,
            q: [0.0; MAX_JOINTS],
            dq: [0.0; MAX_JOINTS],
            q_min: [0.0; MAX_JOINTS],
            q_max: [0.0; MAX_JOINTS],
            applied_command_seq: 0,
        }
    }
}

impl JointState {
    /// Checks everything a reader must not trust: version, codes, counts,
    /// finiteness and ordered limits.
    pub fn validate(&self) -> Result<(), MalformedSample> {
        if self.format_version != FORMAT_VERSION {
            return Err(MalformedSample::FormatVersion(self.format_version));
        }
        RobotCode::try_from(self.robot).map_err(MalformedSample::Code)?;
        PlantState::try_from(self.plant_state).map_err(MalformedSample::Code)?;
        let n = self.n_joints as usize;
        if n == 0 || n > MAX_JOINTS {
            return Err(MalformedSample::Count("n_joints", self.n_joints));
        }
        if !(all_finite(&self.q) && all_finite(&self.dq)) {
            return Err(MalformedSample::NonFinite("q/dq"));
        }
        if !(all_finite(&self.q_min) && all_finite(&self.q_max)) {
            return Err(MalformedSample::NonFinite("q_min/q_max"));
        }
        if (0..n).any(|i| self.q_min[i] >= self.q_max[i]) {
            return Err(MalformedSample::Limits);
        }
        Ok(())
    }
}
