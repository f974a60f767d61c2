//! Ctrl-C and SIGTERM: a flag the long-running commands poll, so that the
//! demo can stop its children and watch can flush its output.

use anyhow::Result;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by the Ctrl-C / SIGTERM handler; long-running commands poll it.
static STOP: AtomicBool = AtomicBool::new(false);

/// True once Ctrl-C or SIGTERM was received.
pub fn interrupted() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Fails with `Interrupted` once Ctrl-C or SIGTERM was received: the check
/// the waiting loops of `demo` and `bench` make between polls.
pub fn check_interrupt() -> Result<()> {
    if interrupted() {
        Err(Interrupted.into())
    } else {
        Ok(())
    }
}

/// The run was interrupted by Ctrl-C / SIGTERM.
#[derive(Debug)]
pub struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

/// Ctrl-C / SIGTERM set `STOP` instead of killing the process, so the demo
/// can stop its children and watch can flush its output.
pub fn install_stop_handler() {
    if let Err(e) = ctrlc::set_handler(|| STOP.store(true, Ordering::Relaxed)) {
        tracing::warn!("cannot install the Ctrl-C handler: {e}");
    }
}
