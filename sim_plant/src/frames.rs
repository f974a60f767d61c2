//! The exact-feature camera at its own rate (`viper-sim --camera-rate-hz R
//! --camera-latency-ms L` without `--camera-render`): the plant's exact
//! `SensorSample` is exposed every 1/R of simulated time and published L
//! later, stamped with its exposure (its `stamp_ns` and `joint_seq` are
//! those of the joint sample of the exposure instant) and stating its
//! `frame_period_ns`, as a real camera (or a camera process of its own)
//! would. Between publications the plant sends no camera sample. Timed in
//! simulated time, so lockstep runs stay reproducible.

use shm_types::SensorSample;
use std::collections::VecDeque;

/// Exposure period and publication delay, ns of simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameTiming {
    pub period_ns: u64,
    pub latency_ns: u64,
}

impl FrameTiming {
    /// From the flags: `rate_hz` frames per second, `latency_ms` ms late.
    pub fn new(rate_hz: f64, latency_ms: f64) -> Result<Self, String> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1000.0) {
            return Err(format!(
                "--camera-rate-hz must be in (0, 1000], got {rate_hz}"
            ));
        }
        if !(latency_ms.is_finite() && (0.0..=1000.0).contains(&latency_ms)) {
            return Err(format!(
                "--camera-latency-ms must be in [0, 1000], got {latency_ms}"
            ));
        }
        Ok(Self {
            period_ns: (1e9 / rate_hz).round() as u64,
            latency_ns: (latency_ms * 1e6).round() as u64,
        })
    }
}

/// Frames exposed and not yet published.
#[derive(Debug, Clone)]
pub struct FrameQueue {
    timing: FrameTiming,
    next_exposure_ns: u64,
    pending: VecDeque<(u64, SensorSample)>,
}

impl FrameQueue {
    pub fn new(timing: FrameTiming) -> Self {
        let frames_in_flight = (timing.latency_ns / timing.period_ns.max(1)) as usize + 2;
        Self {
            timing,
            next_exposure_ns: 0,
            pending: VecDeque::with_capacity(frames_in_flight),
        }
    }

    pub fn timing(&self) -> FrameTiming {
        self.timing
    }

    /// At simulated time `t_ns` with the camera's view `view` of this
    /// instant: exposes a frame when one is due, and returns the newest
    /// frame whose publication instant has come (None: nothing to send).
    pub fn on_sample(&mut self, t_ns: u64, view: &SensorSample) -> Option<SensorSample> {
        if t_ns >= self.next_exposure_ns {
            while self.next_exposure_ns <= t_ns {
                self.next_exposure_ns += self.timing.period_ns;
            }
            let frame = SensorSample {
                frame_period_ns: u32::try_from(self.timing.period_ns).unwrap_or(u32::MAX),
                ..*view
            };
            self.pending
                .push_back((t_ns + self.timing.latency_ns, frame));
        }
        let mut due = None;
        while self.pending.front().is_some_and(|(at, _)| *at <= t_ns) {
            due = self.pending.pop_front().map(|(_, s)| s);
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(seq: u64) -> SensorSample {
        SensorSample {
            seq,
            joint_seq: seq,
            stamp_ns: seq * 1_000_000,
            ..SensorSample::default()
        }
    }

    #[test]
    fn frames_are_exposed_at_the_rate_and_published_their_latency_later() {
        let mut q = FrameQueue::new(FrameTiming::new(30.0, 40.0).expect("valid"));
        let mut sent = Vec::new();
        for k in 0..200u64 {
            if let Some(s) = q.on_sample(k * 1_000_000, &view(k + 1)) {
                sent.push((k, s));
            }
        }
        let ticks: Vec<u64> = sent.iter().map(|(k, _)| *k).collect();
        assert_eq!(
            ticks,
            [40, 74, 107, 140, 174],
            "exposed at 0, 34, 67, 100, 134 ms"
        );
        for (k, s) in &sent {
            assert_eq!(s.frame_period_ns, 33_333_333, "the period is stated");
            assert_eq!(
                s.joint_seq,
                k - 40 + 1,
                "stamped with the joint sample of its exposure, 40 ms earlier"
            );
        }
    }

    #[test]
    fn out_of_range_flags_are_refused_naming_the_flag() {
        for (r, l, flag) in [
            (0.0, 0.0, "rate"),
            (30.0, -1.0, "latency"),
            (f64::NAN, 0.0, "rate"),
        ] {
            let e = FrameTiming::new(r, l).expect_err("refused");
            assert!(e.contains(flag), "{e}");
        }
    }
}
