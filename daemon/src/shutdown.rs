//! SIGINT/SIGTERM: the stop flag the loop polls, and a bounded stop during
//! start-up. The handler is installed before the first start-up step that
//! can block (the instance lock, the recording file, iceoryx2's services);
//! each step checks the flag when it returns. A step that does not return
//! (an iceoryx2 service that never finishes opening, a recording path on a
//! hung file system) cannot check anything, so the handler itself ends the
//! process after [`STARTUP_GRACE`] when the loop has not started: nothing
//! was commanded yet, so there is no zero velocity to publish first. Once
//! the loop runs, it stops through the flag (zero velocity, then exit 0).

use core::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long a start-up step may take to notice the stop flag before the
/// handler ends the process (well within the 1 s a service manager waits).
pub const STARTUP_GRACE: Duration = Duration::from_millis(300);

/// The stop flag and whether the loop has taken over.
#[derive(Clone)]
pub struct Shutdown {
    stop: Arc<AtomicBool>,
    running: Arc<AtomicBool>,
}

impl Shutdown {
    /// Installs the SIGINT/SIGTERM handler.
    pub fn install() -> anyhow::Result<Self> {
        let me = Self {
            stop: Arc::new(AtomicBool::new(false)),
            running: Arc::new(AtomicBool::new(false)),
        };
        let h = me.clone();
        ctrlc::set_handler(move || h.on_signal())
            .map_err(|e| anyhow::anyhow!("cannot install the SIGINT/SIGTERM handler: {e}"))?;
        Ok(me)
    }

    /// Runs in ctrlc's own thread, never in the loop.
    fn on_signal(&self) {
        self.stop.store(true, Ordering::Relaxed);
        let start = Instant::now();
        while start.elapsed() < STARTUP_GRACE {
            if self.running.load(Ordering::Acquire) {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if !self.running.load(Ordering::Acquire) {
            eprintln!(
                "servod: stopped during start-up (a step did not return); nothing was commanded"
            );
            std::process::exit(0);
        }
    }

    /// True once SIGINT or SIGTERM arrived.
    pub fn requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// The flag the loop polls.
    pub fn flag(&self) -> &AtomicBool {
        &self.stop
    }

    /// From now on the loop stops through the flag.
    pub fn loop_started(&self) {
        self.running.store(true, Ordering::Release);
    }
}
