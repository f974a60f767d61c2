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
//! # File layout (`servod-record/3`)
//!
//! | topic                    | schema (encoding)                          | message                  |
//! |--------------------------|--------------------------------------------|--------------------------|
//! | `/servod/raw/request`    | `shm_types::ControlRequest` (servod-raw/N) | exact bytes, per request |
//! | `/servod/raw/joint_state`| `shm_types::JointState` (servod-raw/N)     | exact bytes, when changed|
//! | `/servod/raw/sensor`     | `shm_types::SensorSample` (servod-raw/N)   | exact bytes, when changed|
//! | `/servod/raw/tick`       | `servod::record::TickStamp` (servod-raw/N) | one per tick             |
//! | `/servod/raw/command`    | `shm_types::JointVelocityCommand` (servod-raw/N) | one per tick       |
//! | every `servod_schemas` topic | its JSON Schema (`jsonschema`), `json` | see `servod_schemas::topics`, `::scene` |
//!
//! The viewer topics are the live view's (`servod-bridge --foxglove`):
//! `/servod/telemetry` and the per-quantity topics once per tick, the
//! decoded inputs `/servod/joint_state`, `/servod/sensor` (when changed)
//! and `/servod/command` (per tick), the `foxglove.*` 3D and Image panel
//! topics at 30 Hz of loop time.
//!
//! Raw messages are the `#[repr(C)]` image of the type with zeroed padding
//! (`raw`); the schema data spells out the layout. Per tick the file holds,
//! in order: the requests applied just before the tick, the samples that
//! changed, the `TickStamp` (tick index, `now_ns`, which samples were used,
//! how many requests precede it), the command, then the viewer topics.
//! Log and publish times are wall clock (CLOCK_REALTIME): the loop's
//! monotonic stamp plus `wall_minus_monotonic_ns` of the `servod.clock`
//! metadata, fixed at the start; the payloads keep the monotonic stamps.
//!
//! Metadata record `servod` (first in the file): `record_format`,
//! `payload_format_version`, `scheme`, `parameters` (JSON), `git_revision`,
//! `servod_version`, `mode`, `controller` and `task` (JSON of
//! `ControllerConfig` and `TaskConfig`), and `robot` when servod was
//! configured with one (JSON of `header::RobotRecord`: spec, wire code,
//! links, the URDF document and its SHA-256, limits; new in
//! `servod-record/3`, whose replay still reads `servod-record/2` files).
//! Metadata record `servod.summary` (last): `ticks`, `requests`,
//! `records_dropped` (and `recovered_from` when written by `servod recover`).

pub mod header;
pub mod raw;
pub mod recover;
pub mod replay;
pub mod ring;
pub mod writer;

pub use header::Header;
pub use recover::{recover_file, RecoverReport};
pub use replay::{replay_file, ReplayError, ReplayReport};
pub use ring::{Recorder, RING_CAPACITY};
pub use writer::{start, RecordError, Writer, WriterSummary};

/// Name of the metadata record written when the file is finished.
pub const SUMMARY_NAME: &str = "servod.summary";

/// Name of the metadata record of the clocks (`wall_minus_monotonic_ns`).
pub const CLOCK_NAME: &str = "servod.clock";

/// The raw topics of a recording (exact bytes, for replay); the viewer
/// topics are those of `servod_schemas`.
pub mod topic {
    pub const REQUEST: &str = "/servod/raw/request";
    pub const JOINT: &str = "/servod/raw/joint_state";
    pub const SENSOR: &str = "/servod/raw/sensor";
    pub const TICK: &str = "/servod/raw/tick";
    pub const COMMAND: &str = "/servod/raw/command";
}
