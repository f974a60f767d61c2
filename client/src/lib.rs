//! The client side of servod as a library: the text and JSON renderings of
//! `servoctl` (`output`). The iceoryx2 session and control client (`rpc`)
//! and the telemetry readers (`telemetry`) live in crate `session`, the JSON
//! forms of what leaves the machine (`wire`) in crate `servod_schemas`;
//! they are re-exported here under their old paths.

pub mod output;
pub use servod_schemas::wire;
pub use session::{rpc, telemetry};
