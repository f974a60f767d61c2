//! The monotonic clock and absolute-deadline waits, from the `realtime`
//! crate that `viper-sim` and the benchmarks share.

pub use realtime::clock::*;
