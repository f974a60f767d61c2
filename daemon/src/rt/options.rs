//! Real-time options: SCHED_FIFO priority, CPU affinity, locked memory.
//! Each degrades to a warning when the system refuses it.

/// Bits of `StatusSnapshot::rt_requested` / `rt_granted`.
pub const RT_FIFO: u32 = 1 << 0;
pub const RT_MLOCK: u32 = 1 << 1;
pub const RT_AFFINITY: u32 = 1 << 2;

/// What the user asked for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtOptions {
    /// SCHED_FIFO priority (1..=99).
    pub priority: Option<i32>,
    /// CPU to pin the loop thread to.
    pub cpu: Option<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) and pre-fault the stack.
    pub lock_memory: bool,
}

/// What was granted, with a warning per refusal.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtGrant {
    pub requested: u32,
    pub granted: u32,
    pub warnings: Vec<String>,
}

impl RtOptions {
    /// Applies the options to the calling thread.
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
    // SAFETY: cpu_set_t is plain data; CPU_SET bounds-checks against its size.
    unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        if cpu >= libc::CPU_SETSIZE as usize {
            return Err(format!("cpu {cpu} out of range"));
        }
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(last_os_error());
        }
    }
    Ok(())
}

fn lock_memory() -> Result<(), String> {
    // SAFETY: plain syscall.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(last_os_error());
    }
    prefault_stack();
    Ok(())
}

/// Touches 256 KiB of stack so page faults happen now, not in a tick.
#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; 256 * 1024];
    for i in (0..buf.len()).step_by(4096) {
        // SAFETY: i is in bounds; volatile keeps the write.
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
    // SAFETY: param is valid; 0 = the calling thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(last_os_error());
    }
    Ok(())
}

/// Names of granted bits, for status text.
pub fn describe(bits: u32) -> String {
    let mut v = Vec::new();
    if bits & RT_FIFO != 0 {
        v.push("SCHED_FIFO");
    }
    if bits & RT_MLOCK != 0 {
        v.push("mlockall");
    }
    if bits & RT_AFFINITY != 0 {
        v.push("affinity");
    }
    if v.is_empty() {
        "none".into()
    } else {
        v.join(",")
    }
}
