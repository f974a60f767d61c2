//! The client side of servod as a library: the text and JSON renderings of
//! `servoctl` (`output`), and what every tool that starts a rig shares
//! (`servoctl demo`, `servod-bench`): argument checks (`args`), where the
//! binaries are (`binaries`), the child processes (`children`), Ctrl-C
//! (`interrupt`) and who may start them (`privilege`). The iceoryx2 session
//! and control client (`rpc`) and the telemetry readers (`telemetry`) live
//! in crate `session`, the JSON forms of what leaves the machine (`wire`) in
//! crate `servod_schemas`; they are re-exported here under their old paths.
//!
//! Nothing here links a control law: the scheme names come from
//! `shm_types::SCHEME_NAMES`, the rest through the wire.

pub mod args;
pub mod binaries;
pub mod children;
pub mod exit;
pub mod interrupt;
pub mod output;
pub mod privilege;
pub use servod_schemas::wire;
pub use session::{rpc, telemetry};
