//! The iceoryx2 client side of a servod namespace, shared by `servoctl`
//! (crate `client`) and `servod-bridge` (crate `bridge`): one node per
//! process and the request-response client of `<ns>/control` (`rpc`), and
//! the readers of `<ns>/telemetry` and `<ns>/joint_state` (`telemetry`).
//! Both attach to a namespace exactly alike through this crate, so neither
//! depends on the other.

pub mod rpc;
// `Reader::next` is fallible (`Result<Option<T>>`), so it is not an `Iterator`.
#[allow(clippy::should_implement_trait)]
pub mod telemetry;
