//! Control requests and responses between `servoctl` and `servod`.

use crate::{all_finite, FixedText, MalformedSample, RequestCode, FORMAT_VERSION};
use iceoryx2::prelude::ZeroCopySend;

/// The scheme names a `Switch` request accepts, in servod's registry order
/// (`servo::registry`; `daemon/tests/scheme_names.rs` checks the two agree).
/// Clients check a name here before they start anything, without linking a
/// control law.
pub const SCHEME_NAMES: [&str; 6] = [
    "hold",
    "classic",
    "gpm",
    "directional",
    "fusion",
    "weighted",
];

/// A request on `<ns>/control`. `code` is a `RequestCode`; the other fields
/// are read according to it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::ControlRequest")]
pub struct ControlRequest {
    pub format_version: u32,
    pub code: u32,
    /// Client-chosen id echoed in the response.
    pub id: u64,
    /// Scheme name (`Switch`, `GetParam`) or "scheme.param" (`SetParam`).
    pub name: FixedText<48>,
    /// Padding to the next 8-byte field (write zero).
    pub _pad0: u32,
    /// Scalar argument (`SetGain`, `SetParam`).
    pub value: f64,
    /// Parameter index (`GetParam`).
    pub index: u32,
    pub _pad: u32,
    /// Vector argument (`SetTarget`: t_x, t_y, t_z m, θu_x, θu_y, θu_z rad).
    pub values: [f64; 6],
    /// `SetParam` of a choice parameter: the name of the choice (empty for
    /// a number, which is then in `value`).
    pub choice: FixedText<32>,
    /// Access token (checked by the bridge, ignored locally).
    pub token: FixedText<64>,
}

impl Default for ControlRequest {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            code: RequestCode::Status.code(),
            id: 0,
            name: FixedText::default(),
            _pad0: 0,
            value: 0.0,
            index: 0,
            _pad: 0,
            values: [0.0; 6],
            choice: FixedText::default(),
            token: FixedText::default(),
        }
    }
}

impl ControlRequest {
    pub fn new(code: RequestCode) -> Self {
        Self {
            code: code.code(),
            ..Self::default()
        }
    }

    /// Decodes the request kind, rejecting other layouts and unknown codes.
    pub fn kind(&self) -> Result<RequestCode, MalformedSample> {
        if self.format_version != FORMAT_VERSION {
            return Err(MalformedSample::FormatVersion(self.format_version));
        }
        let code = RequestCode::try_from(self.code).map_err(MalformedSample::Code)?;
        if self.name.len as usize > self.name.bytes.len() {
            return Err(MalformedSample::Count("name.len", self.name.len));
        }
        if self.name.as_str().is_none() {
            return Err(MalformedSample::NotUtf8("name"));
        }
        if code == RequestCode::SetTarget && !all_finite(&self.values) {
            return Err(MalformedSample::NonFinite("values"));
        }
        Ok(code)
    }
}

/// The daemon state as `status` shows it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::StatusSnapshot")]
pub struct StatusSnapshot {
    pub scheme: FixedText<16>,
    /// Fault bits now.
    pub fault: u32,
    /// 1 in lockstep mode.
    pub lockstep: u32,
    /// Padding to the next 8-byte field (write zero).
    pub _pad0: u32,
    pub ticks: u64,
    pub missed_deadlines: u64,
    pub worst_compute_ns: u64,
    /// Samples refused since start (malformed, non-finite, stamped in the
    /// future), each counted once however many ticks held it.
    pub rejected_samples: u64,
    /// Ticks spent in a fault since start.
    pub fault_ticks: u64,
    pub lambda: f64,
    pub error_norm: f64,
    pub error_px: f64,
    pub period_ns: u64,
    pub uptime_ns: u64,
    /// Daemon process id.
    pub pid: u32,
    /// Real-time options granted (bit 0 SCHED_FIFO, 1 mlockall, 2 affinity).
    pub rt_granted: u32,
    /// Real-time options requested (same bits).
    pub rt_requested: u32,
    pub _pad: u32,
    /// Desired pose currently set (t m, θu rad).
    pub target: [f64; 6],
    /// `telemetry::timing_mode` of the loop.
    pub timing_mode: u32,
    pub _pad2: u32,
    /// Phase of the last tick: wake-up minus the stamp of its joint sample, ns.
    pub phase_ns: i64,
    /// Ticks started by a new sample (locked mode) since start.
    pub sample_ticks: u64,
    /// Ticks started by their deadline since start (locked mode: fallbacks).
    pub deadline_ticks: u64,
}

/// One scheme parameter as `servoctl params` lists it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::ParamInfo")]
pub struct ParamInfo {
    /// "scheme.param".
    pub name: FixedText<48>,
    pub unit: FixedText<16>,
    /// Help text; for a choice parameter it ends with the choice names.
    pub help: FixedText<160>,
    /// Padding to the next 8-byte field (write zero).
    pub _pad: u32,
    pub value: f64,
    /// Default value (`default` is a C and C++ keyword).
    pub default_value: f64,
    pub min: f64,
    pub max: f64,
    /// Position of this parameter and how many the scheme has.
    pub index: u32,
    pub count: u32,
}

/// The answer to a `ControlRequest`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::ControlResponse")]
pub struct ControlResponse {
    pub format_version: u32,
    /// `ResponseCode`.
    pub code: u32,
    pub id: u64,
    /// Tick at which the request took effect.
    pub applied_tick: u64,
    /// Human-readable outcome; on error, what was wrong and how to fix it.
    pub message: FixedText<240>,
    /// Padding to the next 8-byte field (write zero).
    pub _pad: u32,
    pub status: StatusSnapshot,
    pub param: ParamInfo,
}

impl Default for ControlResponse {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            code: 0,
            id: 0,
            applied_tick: 0,
            message: FixedText::default(),
            _pad: 0,
            status: StatusSnapshot::default(),
            param: ParamInfo::default(),
        }
    }
}
