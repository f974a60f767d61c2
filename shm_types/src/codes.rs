//! Integer codes carried on the wire, each with a checked conversion.

/// Error for a code read from shared memory that names no known value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownCode {
    pub what: &'static str,
    pub code: u32,
}

impl core::fmt::Display for UnknownCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "unknown {} code {}", self.what, self.code)
    }
}

impl std::error::Error for UnknownCode {}

macro_rules! wire_code {
    ($(#[$doc:meta])* $name:ident, $what:literal { $($(#[$vdoc:meta])* $variant:ident = $value:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vdoc])* $variant = $value),+ }

        impl $name {
            /// Every value, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The code sent on the wire.
            pub const fn code(self) -> u32 { self as u32 }
        }

        impl TryFrom<u32> for $name {
            type Error = $crate::codes::UnknownCode;
            fn try_from(code: u32) -> Result<Self, $crate::codes::UnknownCode> {
                match code {
                    $($value => Ok($name::$variant),)+
                    _ => Err($crate::codes::UnknownCode { what: $what, code }),
                }
            }
        }
    };
}
pub(crate) use wire_code;

wire_code!(
    /// State of the plant's servo interface.
    PlantState, "plant state" {
        /// Brakes on, commands ignored.
        Stopped = 0,
        /// Joint velocity control.
        VelocityControl = 1,
        /// Emergency stop: no motion until reset.
        EmergencyStop = 2,
    }
);

wire_code!(
    /// Robot model carried by a `JointState`.
    RobotCode, "robot" {
        ViperS850 = 0,
        Gantry6 = 1,
        Cartesian2d = 2,
        /// The 7-joint Franka Panda (kinematics::PandaDh).
        PandaDh = 3,
        /// A serial chain read from a URDF file (`kinematics::urdf::UrdfRobot`);
        /// which one is the daemon's and the plant's configuration.
        Urdf = 4,
    }
);

wire_code!(
    /// Kind of a control request.
    RequestCode, "request" {
        /// Snapshot of the daemon state.
        Status = 0,
        /// Switch scheme by name (`ControlRequest::name`).
        Switch = 1,
        /// Set the gain λ of the current scheme (`value`, 1/s).
        SetGain = 2,
        /// Desired camera pose relative to the target (`values[0..6]`:
        /// translation m, θu rad, target frame expressed in the camera frame).
        SetTarget = 3,
        /// Parameter `index` of scheme `name` (empty name: current scheme).
        GetParam = 4,
        /// Set parameter `name` ("scheme.param") to `value`.
        SetParam = 5,
    }
);

wire_code!(
    /// Outcome of a control request.
    ResponseCode, "response" {
        Ok = 0,
        UnknownScheme = 1,
        UnknownParameter = 2,
        OutOfRange = 3,
        NotFinite = 4,
        Malformed = 5,
        Refused = 6,
    }
);

/// Fault bits reported in telemetry and status. Zero means healthy.
pub mod fault {
    /// No sensor sample yet, or the latest is older than the allowed age.
    pub const SENSOR_STALE: u32 = 1 << 0;
    /// No joint sample yet, or the latest is older than the allowed age.
    pub const JOINT_STALE: u32 = 1 << 1;
    /// A sample carried NaN or infinite values.
    pub const NON_FINITE: u32 = 1 << 2;
    /// Fewer visible points than the scheme needs.
    pub const NOT_ENOUGH_POINTS: u32 = 1 << 3;
    /// A sample failed validation (format version, counts, codes).
    pub const MALFORMED: u32 = 1 << 4;
    /// The control law could not compute a command (solver failure).
    pub const SOLVER: u32 = 1 << 5;
    /// The plant reports a state in which it does not move (stopped, e-stop).
    pub const PLANT_NOT_READY: u32 = 1 << 6;
    /// The control law produced a non-finite command.
    pub const NON_FINITE_COMMAND: u32 = 1 << 7;
    /// The plant's watchdog stopped the arm (its `WATCHDOG` flag): zero
    /// velocity until the plant applies servod's commands again, then a ramp.
    pub const PLANT_WATCHDOG: u32 = 1 << 8;
    /// The plant applied a command servod never sent (`applied_command_seq`):
    /// another process commands the plant.
    pub const FOREIGN_COMMAND: u32 = 1 << 9;
    /// Finite joint positions far outside the robot model's limits.
    pub const JOINTS_IMPLAUSIBLE: u32 = 1 << 10;
    /// `n_joints` or the joint limits differ from the robot model's.
    pub const MODEL_MISMATCH: u32 = 1 << 11;
    /// Finite target geometry (model points, pose, depths) beyond any scene.
    pub const TARGET_IMPLAUSIBLE: u32 = 1 << 12;
    /// A sample's seq or stamp went backwards.
    pub const OUT_OF_ORDER: u32 = 1 << 13;
    /// The control law met a non-finite value inside (finite inputs).
    pub const LAW_NON_FINITE: u32 = 1 << 14;
    /// The desired pose projects no usable point (non-finite, behind the camera).
    pub const DESIRED_POSE_INVALID: u32 = 1 << 15;
    /// Recording failed (disk full, I/O error): the file is incomplete.
    pub const RECORDING_FAILED: u32 = 1 << 16;
    /// A sample stamped more than `MAX_STAMP_AHEAD_NS` after servod's clock
    /// read it (another clock, a driver bug): refused, never used for timing.
    pub const STAMP_FUTURE: u32 = 1 << 17;
    /// Two publishers' samples at once on `joint_state` or `sensor`: a second
    /// plant on the namespace (each service carries one plant's samples).
    pub const SECOND_PLANT: u32 = 1 << 18;

    /// Human names of the bits, in bit order.
    pub const NAMES: [(u32, &str); 19] = [
        (SENSOR_STALE, "sensor-stale"),
        (JOINT_STALE, "joint-stale"),
        (NON_FINITE, "non-finite-input"),
        (NOT_ENOUGH_POINTS, "not-enough-points"),
        (MALFORMED, "malformed-input"),
        (SOLVER, "solver-failure"),
        (PLANT_NOT_READY, "plant-not-ready"),
        (NON_FINITE_COMMAND, "non-finite-command"),
        (PLANT_WATCHDOG, "plant-watchdog"),
        (FOREIGN_COMMAND, "foreign-command"),
        (JOINTS_IMPLAUSIBLE, "joints-implausible"),
        (MODEL_MISMATCH, "model-mismatch"),
        (TARGET_IMPLAUSIBLE, "target-implausible"),
        (OUT_OF_ORDER, "out-of-order"),
        (LAW_NON_FINITE, "law-non-finite"),
        (DESIRED_POSE_INVALID, "desired-pose-invalid"),
        (RECORDING_FAILED, "recording-failed"),
        (STAMP_FUTURE, "stamp-future"),
        (SECOND_PLANT, "second-plant"),
    ];

    /// Comma-separated names of the set bits ("none" when healthy).
    pub fn describe(bits: u32) -> String {
        if bits == 0 {
            return "none".to_string();
        }
        NAMES
            .iter()
            .filter(|(b, _)| bits & b != 0)
            .map(|(_, n)| *n)
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// Per-joint limit flag bits in `JointState::limit_flags`.
pub mod limit {
    /// The joint is stopped at its lower hard limit.
    pub const AT_LOWER: u8 = 1 << 0;
    /// The joint is stopped at its upper hard limit.
    pub const AT_UPPER: u8 = 1 << 1;
    /// The command to this joint was saturated.
    pub const SATURATED: u8 = 1 << 2;
}

/// Plant flag bits in `JointState::plant_flags`.
pub mod plant_flag {
    /// The watchdog stopped the arm: no fresh command within its timeout.
    pub const WATCHDOG: u32 = 1 << 0;
    /// The plant runs in lockstep mode.
    pub const LOCKSTEP: u32 = 1 << 1;
    /// A joint has been stopped at a hard limit since start.
    pub const LIMIT_HIT: u32 = 1 << 2;
    /// The vendor's controller ended the motion (a reflex, a communication
    /// abort); the plant reports `Stopped` until an `Enable` recovers.
    pub const ROBOT_FAULT: u32 = 1 << 3;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_codes_are_rejected() {
        assert_eq!(PlantState::try_from(1), Ok(PlantState::VelocityControl));
        assert!(
            PlantState::try_from(7).is_err(),
            "code 7 names no plant state"
        );
        assert!(
            RequestCode::try_from(u32::MAX).is_err(),
            "garbage request code"
        );
    }

    #[test]
    fn fault_bits_describe_themselves() {
        assert_eq!(fault::describe(0), "none");
        assert_eq!(
            fault::describe(fault::SENSOR_STALE | fault::NON_FINITE),
            "sensor-stale,non-finite-input"
        );
    }
}
