//! Recording and bit-exact replay of the control loop (`servod --record`,
//! `servod replay`).
//!
//! The tick hands fixed-size records to a preallocated lock-free SPSC ring
//! (`ring`); a writer thread (`writer`) turns them into an MCAP file, the
//! log format Foxglove, PlotJuggler and the ROS 2 tools open. `replay`
//! rebuilds a `Controller` from the file's header, feeds it every tick's
//! recorded inputs and requests in order, and compares each command with the
//! recorded one bit for bit.
//!
//! # File layout (`servod-record/1`)
//!
//! | topic                | schema (encoding)                          | message                  |
//! |----------------------|--------------------------------------------|--------------------------|
//! | `/servod/request`    | `shm_types::ControlRequest` (servod-raw/1) | exact bytes, per request |
//! | `/servod/joint_state`| `shm_types::JointState` (servod-raw/1)     | exact bytes, when changed|
//! | `/servod/sensor`     | `shm_types::SensorSample` (servod-raw/1)   | exact bytes, when changed|
//! | `/servod/tick`       | `servod::record::TickStamp` (servod-raw/1) | one per tick             |
//! | `/servod/command`    | `shm_types::JointVelocityCommand` (servod-raw/1) | one per tick       |
//! | `/servod/telemetry`  | `shm_types::Telemetry` (jsonschema), `json`| one per tick             |
//!
//! Raw messages are the `#[repr(C)]` image of the type with zeroed padding
//! (`raw`); the schema data spells out the layout. Per tick the file holds,
//! in order: the requests applied just before the tick, the samples that
//! changed, the `TickStamp` (tick index, `now_ns`, which samples were used,
//! how many requests precede it), the command, the telemetry. Log time is
//! the tick's `now_ns`; publish time is the payload's own stamp.
//!
//! Metadata record `servod` (first in the file): `record_format`,
//! `payload_format_version`, `scheme`, `parameters` (JSON), `git_revision`,
//! `servod_version`, `mode`, `controller` and `task` (JSON of
//! `ControllerConfig` and `TaskConfig`). Metadata record `servod.summary`
//! (last): `ticks`, `requests`, `records_dropped`.

pub mod header;
pub mod raw;
pub mod replay;
pub mod ring;
pub mod telemetry;
pub mod writer;

pub use header::Header;
pub use replay::{replay_file, ReplayError, ReplayReport};
pub use ring::{Recorder, RING_CAPACITY};
pub use writer::{start, RecordError, Writer, WriterSummary};

/// Name of the metadata record written when the file is finished.
pub const SUMMARY_NAME: &str = "servod.summary";

/// The topics of a recording.
pub mod topic {
    pub const REQUEST: &str = "/servod/request";
    pub const JOINT: &str = "/servod/joint_state";
    pub const SENSOR: &str = "/servod/sensor";
    pub const TICK: &str = "/servod/tick";
    pub const COMMAND: &str = "/servod/command";
    pub const TELEMETRY: &str = "/servod/telemetry";
}
