//! Real-time options of `servod` and `viper-sim`: SCHED_FIFO priority, CPU
//! affinity, locked and pre-faulted memory. Each one the system refuses
//! degrades to a warning; the process runs anyway.
//!
//! The bits are those of `StatusSnapshot::rt_granted` on the wire (bit 0
//! SCHED_FIFO, 1 mlockall, 2 affinity), so reports show both processes alike.

use serde::{Deserialize, Serialize};

/// Bit of SCHED_FIFO in `RtGrant::requested` / `granted`.
pub const RT_FIFO: u32 = 1 << 0;
/// Bit of mlockall.
pub const RT_MLOCK: u32 = 1 << 1;
/// Bit of CPU affinity.
pub const RT_AFFINITY: u32 = 1 << 2;

/// What the user asked for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtOptions {
    /// SCHED_FIFO priority (1..=99).
    pub priority: Option<i32>,
    /// CPU to pin the loop thread to.
    pub cpu: Option<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) and pre-fault 256 KiB of stack.
    pub lock_memory: bool,
}

/// What was granted, with one warning (and its remedy) per refusal.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtGrant {
    pub requested: u32,
    pub granted: u32,
    pub warnings: Vec<String>,
}

impl RtOptions {
    /// Applies the options to the calling thread (and, for mlockall, the process).
    pub fn apply(&self) -> RtGrant {
        let mut g = RtGrant::default();
        if let Some(cpu) = self.cpu {
            g.requested |= RT_AFFINITY;
            match pin_to_cpu(cpu) {
                Ok(()) => g.granted |= RT_AFFINITY,
                Err(e) => g
                    .warnings
                    .push(format!("--cpu {cpu} refused ({e}); running unpinned")),
            }
        }
        if self.lock_memory {
            g.requested |= RT_MLOCK;
            match lock_memory() {
                Ok(()) => g.granted |= RT_MLOCK,
                Err(e) => g.warnings.push(format!(
                    "--lock-memory refused ({e}); raise `ulimit -l` or grant CAP_IPC_LOCK"
                )),
            }
        }
        if let Some(p) = self.priority {
            g.requested |= RT_FIFO;
            match set_fifo(p) {
                Ok(()) => g.granted |= RT_FIFO,
                Err(e) => g.warnings.push(format!(
                    "--rt-priority {p} refused ({e}); run with CAP_SYS_NICE or an rtprio limit"
                )),
            }
        }
        g
    }
}

fn last_os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(format!("cpu {cpu} out of range"));
    }
    // SAFETY: cpu_set_t is plain data, zero is a valid empty set; `cpu` is
    // below CPU_SETSIZE; 0 names the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(last_os_error());
        }
    }
    Ok(())
}

fn lock_memory() -> Result<(), String> {
    // SAFETY: plain syscall without pointers.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(last_os_error());
    }
    prefault_stack();
    Ok(())
}

/// Touches 256 KiB of stack so its page faults happen now, not in a tick.
#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; 256 * 1024];
    for i in (0..buf.len()).step_by(4096) {
        // SAFETY: i < buf.len(); the volatile write keeps the touch.
        unsafe { core::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    core::hint::black_box(&buf);
}

fn set_fifo(priority: i32) -> Result<(), String> {
    if !(1..=99).contains(&priority) {
        return Err(format!("priority {priority} outside 1..=99"));
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param; 0 names the calling thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(last_os_error());
    }
    Ok(())
}

/// Names of the granted bits, e.g. "SCHED_FIFO,mlockall" or "none".
pub fn describe(bits: u32) -> String {
    let names: Vec<&str> = [
        (RT_FIFO, "SCHED_FIFO"),
        (RT_MLOCK, "mlockall"),
        (RT_AFFINITY, "affinity"),
    ]
    .iter()
    .filter(|(bit, _)| bits & bit != 0)
    .map(|&(_, name)| name)
    .collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_requested_means_nothing_granted_and_no_warning() {
        let g = RtOptions::default().apply();
        assert_eq!(g, RtGrant::default(), "no option, no effect");
    }

    #[test]
    fn an_out_of_range_priority_is_a_warning_not_a_failure() {
        let g = RtOptions {
            priority: Some(120),
            ..RtOptions::default()
        }
        .apply();
        assert_eq!(g.requested, RT_FIFO, "SCHED_FIFO was requested");
        assert_eq!(g.granted & RT_FIFO, 0, "priority 120 cannot be granted");
        assert!(
            g.warnings[0].contains("--rt-priority 120") && g.warnings[0].contains("CAP_SYS_NICE"),
            "the warning names the flag and the remedy: {:?}",
            g.warnings
        );
    }

    #[test]
    fn bits_are_described_by_name() {
        assert_eq!(describe(0), "none", "no bit");
        assert_eq!(
            describe(RT_FIFO | RT_AFFINITY),
            "SCHED_FIFO,affinity",
            "two bits in a fixed order"
        );
    }
}
