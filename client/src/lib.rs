//! The client side of servod as a library: the iceoryx2 session and control
//! client (`rpc`), the telemetry readers (`telemetry`), the text and JSON
//! renderings of `servoctl` (`output`) and the JSON form of control requests,
//! responses and telemetry used over the network (`wire`).
//!
//! `servoctl` is built on it, and so is `servod-bridge` (crate `bridge`), which
//! attaches to a namespace exactly like `servoctl` does and prints through the
//! same code, so a remote `servoctl` shows what a local one shows.

pub mod output;
pub mod rpc;
// `Reader::next` is fallible (`Result<Option<T>>`), so it is not an `Iterator`.
#[allow(clippy::should_implement_trait)]
pub mod telemetry;
pub mod wire;
