//! The plant loop's wait for a deadline.

use realtime::clock::{now_ns, sleep_until};

/// Waits until `deadline_ns`: sleeps, then spins the last `spin_ns`.
pub fn wait_until(deadline_ns: u64, spin_ns: u64) {
    if spin_ns == 0 {
        sleep_until(deadline_ns);
        return;
    }
    sleep_until(deadline_ns.saturating_sub(spin_ns));
    while now_ns() < deadline_ns {
        core::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spinning_waits_until_the_deadline() {
        let deadline = now_ns() + 1_000_000;
        wait_until(deadline, 200_000);
        assert!(now_ns() >= deadline, "never wakes before the deadline");
    }
}
