//! Real-time options (SCHED_FIFO, affinity, mlockall), from the `realtime`
//! crate that `viper-sim` shares, so both processes report them alike.

pub use realtime::options::*;
