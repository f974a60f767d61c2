//! How the loop is timed (`--timing`, `--sample-wait`), the settings of a
//! locked loop, and the timing counters the status reports. Plain data:
//! the locked loop itself is in `locked.rs`.

use shm_types::timing_mode;

/// How the loop is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Timing {
    /// Own absolute deadlines, at any phase to the plant.
    #[default]
    Clock,
    /// Locked to the plant's samples, deadline as fallback.
    Locked(SampleWait),
}

/// How a locked loop waits for the plant's samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SampleWait {
    /// `ppoll` on the socket of the `sample_event` listener.
    #[default]
    Event,
    /// Sleep until the tick's window opens, then busy-poll the joint
    /// subscriber (about half a core; for an isolated CPU); while no sample
    /// is due, wait on the event.
    Spin,
    /// Wait on the event, but busy-poll from `window_ns` before the instant
    /// the next sample is due (a period after the last one) until
    /// `window_ns` after it; back to the event when the sample is later.
    Hybrid { window_ns: u64 },
}

/// Spin window of `hybrid` without `:US`, ns: about twice the event
/// wake-up of the 2-core VM measured in BENCHMARKS.md.
pub const DEFAULT_HYBRID_WINDOW_NS: u64 = 50_000;

impl SampleWait {
    /// Parses `event`, `spin`, `hybrid` or `hybrid:US` (US ≥ 1).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "event" => Some(Self::Event),
            "spin" => Some(Self::Spin),
            "hybrid" => Some(Self::Hybrid {
                window_ns: DEFAULT_HYBRID_WINDOW_NS,
            }),
            _ => {
                let us: u64 = s.strip_prefix("hybrid:")?.parse().ok()?;
                let window_ns = us.checked_mul(1000).filter(|&ns| ns > 0)?;
                Some(Self::Hybrid { window_ns })
            }
        }
    }
}

impl Timing {
    /// The names `--timing` accepts.
    pub const NAMES: [&'static str; 2] = ["clock", "locked"];
    /// The names `--sample-wait` accepts.
    pub const WAITS: [&'static str; 3] = ["event", "spin", "hybrid[:US]"];

    /// Parses `--timing` and `--sample-wait` (the wait matters only when locked).
    pub fn parse(timing: &str, wait: &str) -> Option<Self> {
        let wait = SampleWait::parse(wait)?;
        match timing {
            "clock" => Some(Self::Clock),
            "locked" => Some(Self::Locked(wait)),
            _ => None,
        }
    }

    /// `shm_types::timing_mode` code of this timing (lockstep is apart).
    pub fn code(self) -> u32 {
        match self {
            Self::Clock => timing_mode::CLOCK,
            Self::Locked(SampleWait::Event) => timing_mode::LOCKED,
            Self::Locked(SampleWait::Spin) => timing_mode::LOCKED_SPIN,
            Self::Locked(SampleWait::Hybrid { .. }) => timing_mode::LOCKED_HYBRID,
        }
    }
}

/// Settings of a locked loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LockConfig {
    pub wait: SampleWait,
    /// How long after the expected instant of the next sample the fallback
    /// deadline falls, ns (default: half a period).
    pub slack_ns: u64,
}

/// Timing counters the status reports (kept by the loop in the controller).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TimingStatus {
    pub mode: u32,
    pub phase_ns: i64,
    pub sample_ticks: u64,
    pub deadline_ticks: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_names_parse_and_unknown_ones_are_refused() {
        assert_eq!(Timing::parse("clock", "event"), Some(Timing::Clock));
        assert_eq!(
            Timing::parse("locked", "event"),
            Some(Timing::Locked(SampleWait::Event))
        );
        assert_eq!(
            Timing::parse("locked", "spin"),
            Some(Timing::Locked(SampleWait::Spin))
        );
        assert_eq!(
            Timing::parse("locked", "hybrid"),
            Some(Timing::Locked(SampleWait::Hybrid {
                window_ns: DEFAULT_HYBRID_WINDOW_NS
            }))
        );
        assert_eq!(
            Timing::parse("locked", "hybrid:30"),
            Some(Timing::Locked(SampleWait::Hybrid { window_ns: 30_000 })),
            "a window in µs"
        );
        assert_eq!(Timing::parse("pll", "event"), None, "unknown timing");
        assert_eq!(Timing::parse("locked", "futex"), None, "unknown wait");
        for bad in [
            "hybrid:0",
            "hybrid:-5",
            "hybrid:",
            "hybrid:1e3",
            "hybrid:99999999999999999",
        ] {
            assert_eq!(Timing::parse("locked", bad), None, "{bad} refused");
        }
        assert_eq!(
            Timing::Locked(SampleWait::Spin).code(),
            timing_mode::LOCKED_SPIN,
            "spin has its own code"
        );
    }
}
