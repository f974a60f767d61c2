//! Requests to the plant (`<ns>/plant_control`): state changes and, for
//! tests and demos, fault injection.

use crate::{FixedText, FORMAT_VERSION, MAX_JOINTS};
use iceoryx2::prelude::ZeroCopySend;

crate::codes::wire_code!(
    /// Kind of a plant request.
    PlantRequestCode, "plant request" {
        /// Current joint state in the response.
        Status = 0,
        /// Enter velocity control.
        Enable = 1,
        /// Stop (brakes on, commands ignored).
        Stop = 2,
        /// Emergency stop: no motion until `Enable`.
        EmergencyStop = 3,
        /// Move instantly to `q` (only allowed while stopped or in lockstep
        /// before the first command; for tests and experiments).
        Teleport = 4,
        /// Inject a fault for `duration_s` (`fault` is a `PlantFault` code).
        InjectFault = 5,
    }
);

crate::codes::wire_code!(
    /// Faults the plant can inject into its own outputs.
    PlantFault, "plant fault" {
        /// Publish no sensor samples.
        SensorDropout = 0,
        /// Publish no joint states.
        JointDropout = 1,
        /// Put NaN into the sensor sample's points.
        SensorNan = 2,
        /// Put +inf into the joint positions.
        JointInf = 3,
        /// Keep publishing the same old sensor stamp (frozen camera).
        SensorFrozen = 4,
        /// Mark all but one target point not visible.
        PointsHidden = 5,
    }
);

/// A request to the plant.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::PlantRequest")]
pub struct PlantRequest {
    pub format_version: u32,
    pub code: u32,
    pub id: u64,
    /// `Teleport` target (rad or m).
    pub q: [f64; MAX_JOINTS],
    /// `InjectFault`: `PlantFault` code.
    pub fault: u32,
    pub _pad: u32,
    /// `InjectFault`: how long, s (simulated time in lockstep, wall time otherwise).
    pub duration_s: f64,
}

impl Default for PlantRequest {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            code: 0,
            id: 0,
            q: [0.0; MAX_JOINTS],
            fault: 0,
            _pad: 0,
            duration_s: 0.0,
        }
    }
}

/// The plant's answer: ok (code 0) or an error message, and its joint state.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::PlantResponse")]
pub struct PlantResponse {
    pub format_version: u32,
    /// `ResponseCode`.
    pub code: u32,
    pub id: u64,
    pub message: FixedText<160>,
    /// Padding to the next 8-byte field (write zero).
    pub _pad: u32,
    pub joint_state: crate::JointState,
}

impl Default for PlantResponse {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            code: 0,
            id: 0,
            message: FixedText::default(),
            _pad: 0,
            joint_state: crate::JointState::default(),
        }
    }
}
