//! The monotonic clock and absolute-deadline sleeps (clock_nanosleep with
//! TIMER_ABSTIME), so that work time never pushes the next tick back.

/// CLOCK_MONOTONIC now, ns.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid out-pointer; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until the monotonic clock reaches `deadline_ns` (restarting on
/// signals).
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: ts is valid; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                core::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// How the loop waits for its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Sleep to the absolute deadline.
    Sleep,
    /// Sleep until `spin_ns` before the deadline, then spin on the clock.
    SleepThenSpin { spin_ns: u64 },
}

impl WaitStrategy {
    /// Waits until `deadline_ns`; returns the wake-up time.
    pub fn wait(self, deadline_ns: u64) -> u64 {
        match self {
            Self::Sleep => sleep_until(deadline_ns),
            Self::SleepThenSpin { spin_ns } => {
                sleep_until(deadline_ns.saturating_sub(spin_ns));
                while now_ns() < deadline_ns {
                    core::hint::spin_loop();
                }
            }
        }
        now_ns()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleeping_until_a_deadline_returns_after_it() {
        let deadline = now_ns() + 2_000_000;
        sleep_until(deadline);
        assert!(now_ns() >= deadline, "woke before the absolute deadline");
    }

    #[test]
    fn the_spin_strategy_also_returns_at_or_after_the_deadline() {
        let deadline = now_ns() + 2_000_000;
        let woke = WaitStrategy::SleepThenSpin { spin_ns: 500_000 }.wait(deadline);
        assert!(woke >= deadline, "spun out before the deadline");
    }
}
