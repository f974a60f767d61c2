//! The machine a benchmark ran on: CPU model (`/proc/cpuinfo`), cores,
//! kernel release (`uname -r`), whether the kernel is PREEMPT_RT, and the
//! real-time options each process asked for and got.

use serde::Serialize;

/// Bits of `StatusSnapshot::rt_granted` (servod) and `RtGrant` (viper-sim, bench).
const RT_FIFO: u32 = 1 << 0;
const RT_MLOCK: u32 = 1 << 1;
const RT_AFFINITY: u32 = 1 << 2;

/// Where the benchmark ran.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    pub cpu_model: String,
    /// CPUs this process may run on.
    pub cores: usize,
    /// `uname -r`.
    pub kernel: String,
    /// The kernel is PREEMPT_RT (`/sys/kernel/realtime` or `uname -v`).
    pub preempt_rt: bool,
}

impl Machine {
    pub fn probe() -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let (release, version) = uname();
        let realtime_flag = std::fs::read_to_string("/sys/kernel/realtime")
            .map(|s| s.trim() == "1")
            .unwrap_or(false);
        Self {
            cpu_model: cpu_model(&cpuinfo).unwrap_or_else(|| "unknown".into()),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            kernel: release,
            preempt_rt: realtime_flag || version.contains("PREEMPT_RT"),
        }
    }
}

/// The first `model name` of a `/proc/cpuinfo` text.
pub fn cpu_model(cpuinfo: &str) -> Option<String> {
    cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// (release, version) of the running kernel.
fn uname() -> (String, String) {
    // SAFETY: utsname is plain data; uname fills it with NUL-terminated strings.
    let mut u: libc::utsname = unsafe { core::mem::zeroed() };
    // SAFETY: `u` is a valid, writable utsname.
    if unsafe { libc::uname(&mut u) } != 0 {
        return ("unknown".into(), String::new());
    }
    let text = |field: &[libc::c_char]| {
        let bytes: Vec<u8> = field
            .iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8)
            .collect();
        String::from_utf8_lossy(&bytes).into_owned()
    };
    (text(&u.release), text(&u.version))
}

/// Real-time options of one process: what it asked for and what it got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RtState {
    pub requested: RtFlags,
    pub granted: RtFlags,
}

/// The three real-time options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RtFlags {
    pub sched_fifo: bool,
    pub mlockall: bool,
    pub affinity: bool,
}

impl RtFlags {
    pub fn from_bits(bits: u32) -> Self {
        Self {
            sched_fifo: bits & RT_FIFO != 0,
            mlockall: bits & RT_MLOCK != 0,
            affinity: bits & RT_AFFINITY != 0,
        }
    }
}

impl RtState {
    pub fn from_bits(requested: u32, granted: u32) -> Self {
        Self {
            requested: RtFlags::from_bits(requested),
            granted: RtFlags::from_bits(granted),
        }
    }

    /// Text for the table, e.g. "SCHED_FIFO yes, mlockall refused".
    pub fn text(&self) -> String {
        let one = |name: &str, req: bool, got: bool| match (req, got) {
            (false, _) => format!("{name} not asked"),
            (true, true) => format!("{name} granted"),
            (true, false) => format!("{name} REFUSED"),
        };
        [
            one(
                "SCHED_FIFO",
                self.requested.sched_fifo,
                self.granted.sched_fifo,
            ),
            one("mlockall", self.requested.mlockall, self.granted.mlockall),
            one("affinity", self.requested.affinity, self.granted.affinity),
        ]
        .join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_model_is_the_first_model_name_line() {
        let text = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) Processor\nmodel name\t: other\n";
        assert_eq!(
            cpu_model(text).as_deref(),
            Some("Intel(R) Xeon(R) Processor"),
            "first model name, trimmed"
        );
        assert_eq!(cpu_model("processor : 0\n"), None, "no model name line");
    }

    #[test]
    fn the_probe_reports_a_kernel_and_at_least_one_core() {
        let m = Machine::probe();
        assert!(m.cores >= 1, "at least one core");
        assert!(
            !m.kernel.is_empty() && m.kernel != "unknown",
            "uname -r works on Linux: {m:?}"
        );
    }

    #[test]
    fn rt_bits_decode_like_the_daemon_status() {
        let s = RtState::from_bits(0b011, 0b010);
        assert!(
            s.requested.sched_fifo && s.requested.mlockall,
            "asked for both"
        );
        assert!(
            !s.granted.sched_fifo && s.granted.mlockall,
            "got only mlockall"
        );
        assert_eq!(
            s.text(),
            "SCHED_FIFO REFUSED, mlockall granted, affinity not asked",
            "table text"
        );
    }
}
