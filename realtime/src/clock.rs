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

/// Waits up to `timeout` for `fd` to become readable (`ppoll`; a signal
/// ends the wait early). Returns false on a `ppoll` error, so the caller can
/// fall back to sleeping. The event sockets of
/// iceoryx2 listeners are waited on this way: their own `timed_wait` sleeps
/// in ~10 ms steps on this machine.
pub fn wait_readable(fd: i32, timeout: core::time::Duration) -> bool {
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timeout, no signal mask change.
    unsafe { libc::ppoll(&mut pfd, 1, &ts, core::ptr::null()) >= 0 }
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

    #[test]
    fn wait_readable_returns_at_once_on_data_and_after_the_timeout_without() {
        let mut fds = [0i32; 2];
        // SAFETY: fds has room for the two descriptors pipe(2) writes.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0, "pipe");
        let timeout = core::time::Duration::from_millis(20);
        let t0 = now_ns();
        assert!(wait_readable(fds[0], timeout), "an empty pipe is no error");
        let waited = now_ns() - t0;
        assert!(waited >= 19_000_000, "waited the timeout: {waited} ns");
        // SAFETY: writes one byte from a valid buffer to the pipe's write end.
        assert_eq!(unsafe { libc::write(fds[1], [1u8].as_ptr().cast(), 1) }, 1);
        let t1 = now_ns();
        assert!(wait_readable(fds[0], core::time::Duration::from_secs(5)));
        assert!(now_ns() - t1 < 1_000_000_000, "data wakes it at once");
        // SAFETY: closes the two descriptors pipe(2) opened.
        unsafe {
            libc::close(fds[0]);
            libc::close(fds[1]);
        }
    }
}
