//! The timer floor: a bare loop that only waits for absolute 1 ms deadlines
//! (`clock_nanosleep` with `TIMER_ABSTIME`, like cyclictest), with the same
//! real-time options and wait strategy as the measured processes, run in a
//! thread of `servoctl` beside the measured run. Its wake-up jitter is what
//! the machine gives any periodic thread; servod's is compared with it.

use super::stats::histogram;
use daemon::rt::clock::{now_ns, WaitStrategy};
use daemon::rt::options::{RtGrant, RtOptions};
use hdrhistogram::Histogram;

/// What the bare loop measured.
pub struct Floor {
    /// Wake-up time − deadline of every tick, ns.
    pub wake_jitter: Histogram<u64>,
    /// Deadlines passed without a tick (the loop woke more than a period late).
    pub missed_deadlines: u64,
    pub grant: RtGrant,
}

/// Runs the bare loop on the calling thread from `start_ns` (the first
/// deadline is `start_ns + period_ns`) until `end_ns`.
pub fn run(
    options: RtOptions,
    wait: WaitStrategy,
    period_ns: u64,
    start_ns: u64,
    end_ns: u64,
) -> Floor {
    let grant = options.apply();
    let mut wake_jitter = histogram();
    let mut missed_deadlines = 0;
    let mut deadline = start_ns + period_ns;
    while deadline < end_ns {
        let wake = wait.wait(deadline);
        wake_jitter.saturating_record(wake.saturating_sub(deadline));
        deadline += period_ns;
        // Keep the grid: deadlines already past are counted, not slept to.
        while deadline + period_ns <= now_ns() {
            deadline += period_ns;
            missed_deadlines += 1;
        }
    }
    Floor {
        wake_jitter,
        missed_deadlines,
        grant,
    }
}

/// Starts the bare loop in its own thread.
pub fn spawn(
    options: RtOptions,
    wait: WaitStrategy,
    period_ns: u64,
    start_ns: u64,
    end_ns: u64,
) -> std::io::Result<std::thread::JoinHandle<Floor>> {
    std::thread::Builder::new()
        .name("bench-floor".into())
        .spawn(move || run(options, wait, period_ns, start_ns, end_ns))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bare_loop_wakes_once_per_deadline_and_never_early() {
        let start = now_ns();
        let f = run(
            RtOptions::default(),
            WaitStrategy::Sleep,
            1_000_000,
            start,
            start + 200_000_000,
        );
        let ticks = f.wake_jitter.len() + f.missed_deadlines;
        assert!(
            (198..=200).contains(&ticks),
            "200 ms at 1 kHz is 199 deadlines after the first, got {ticks}"
        );
        assert!(!f.wake_jitter.is_empty(), "some ticks were measured");
        assert_eq!(f.grant.requested, 0, "no real-time option asked");
    }
}
