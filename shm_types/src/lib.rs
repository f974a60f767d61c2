//! Wire types of servod: the payloads exchanged over iceoryx2 shared memory.
//!
//! Every message is `#[repr(C)]`, `Copy`, fixed size, with an explicit
//! `#[type_name]` and a `seq` / monotonic `stamp_ns`. Anything that is a
//! choice among values travels as an integer code with a checked `TryFrom`
//! (`codes`), never as a Rust enum read from shared memory. Field names carry
//! their units. Nothing here has logic beyond validation.

pub mod codes;
pub mod command;
pub mod control;
pub mod image;
pub mod iox2_root;
pub mod joint_state;
pub mod plant_control;
pub mod sensor;
pub mod services;
pub mod telemetry;
pub mod text;

pub use codes::*;
pub use command::JointVelocityCommand;
pub use control::{ControlRequest, ControlResponse, ParamInfo, StatusSnapshot, SCHEME_NAMES};
pub use image::{
    FrameGate, ImageEncoding, ImageFrame, ImageHeader, MalformedImage, MAX_IMAGE_BYTES,
    MAX_IMAGE_HEIGHT, MAX_IMAGE_WIDTH,
};
pub use joint_state::JointState;
pub use plant_control::{PlantFault, PlantRequest, PlantRequestCode, PlantResponse};
pub use sensor::{CameraIntrinsics, ImagePoint, Occluder, SensorSample};
pub use services::ServiceNames;
pub use telemetry::{tick_cause, timing_mode, Telemetry};
pub use text::FixedText;

/// Format version of every payload in this crate; bumped on any layout change.
pub const FORMAT_VERSION: u32 = 2;

/// Number of joints of every robot the payloads carry (unused joints are zero):
/// seven, for the redundant arms (Panda, iiwa, Gen3, xArm7).
pub const MAX_JOINTS: usize = 7;

/// Padding after `JointState::limit_flags` to the next 8-byte boundary.
pub const LIMIT_FLAGS_PAD: usize = 8 - MAX_JOINTS;

/// How far a sample's stamp may lie after servod's clock reading of it, ns.
/// With one `CLOCK_MONOTONIC` for every process a sample is always stamped
/// before servod reads it; the margin covers clocks read on other cores.
/// A later stamp is `fault::STAMP_FUTURE`: the sample is refused and never
/// moves servod's tick.
pub const MAX_STAMP_AHEAD_NS: u64 = 1_000_000;

/// Longest frame period a camera may state (`SensorSample::frame_period_ns`),
/// ns: 1 s, a 1 Hz camera. A longer one is `malformed`.
pub const MAX_FRAME_PERIOD_NS: u32 = 1_000_000_000;

/// Largest number of target points the eye-in-hand camera reports.
pub const MAX_POINTS: usize = 16;

/// Largest number of end-effector markers the eye-to-hand camera reports.
pub const MAX_MARKERS: usize = 32;

/// Largest number of constraint weights reported in telemetry
/// (joints + eye-in-hand u,v + eye-to-hand u,v).
pub const MAX_WEIGHTS: usize = MAX_JOINTS + 2 * MAX_POINTS + 2 * MAX_MARKERS;

/// Checks that every value of a slice is finite.
pub fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

/// Why a sample read from shared memory was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MalformedSample {
    /// Written by a build with another payload layout.
    FormatVersion(u32),
    /// An integer code that names nothing.
    Code(UnknownCode),
    /// A count beyond its array.
    Count(&'static str, u32),
    /// A flag that is neither 0 nor 1.
    Flag,
    /// NaN or infinity in the named fields.
    NonFinite(&'static str),
    /// Joint limits not ordered (q_min < q_max).
    Limits,
    /// Text of the named field whose length fits but whose bytes are not UTF-8.
    NotUtf8(&'static str),
}

impl core::fmt::Display for MalformedSample {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::FormatVersion(v) => {
                write!(
                    f,
                    "payload format version {v}, this build reads version {FORMAT_VERSION} \
                     (written by another servod build: run the same build on both sides)"
                )
            }
            Self::Code(c) => write!(f, "{c}"),
            Self::Count(what, n) => write!(f, "{what} = {n} is beyond capacity"),
            Self::Flag => f.write_str("a visibility flag is neither 0 nor 1"),
            Self::NonFinite(what) => write!(f, "non-finite value in {what}"),
            Self::Limits => f.write_str("joint limits are not ordered"),
            Self::NotUtf8(what) => write!(f, "{what} is not valid UTF-8"),
        }
    }
}

impl std::error::Error for MalformedSample {}
