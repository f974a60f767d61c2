//! servod: the real-time visual-servoing daemon (library part).
//!
//! - `control`: the control laws (pure, allocation-free).

pub mod control;
