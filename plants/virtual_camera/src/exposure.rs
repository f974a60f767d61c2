//! The camera's clock: joint samples arrive at the arm's rate; an exposure
//! is taken at the first joint sample at or after each exposure instant
//! (every 1/rate from the first sample), stamped with that sample's stamp
//! and seq, and its frame is published `latency` after the exposure.
//!
//! The frames waiting for their publication time sit in a fixed ring, so a
//! camera slower than the arm, or a latency of many arm cycles, costs no
//! allocation per frame.

use shm_types::SensorSample;

/// Frames in flight at most (latency × rate); more are dropped (counted).
pub const MAX_IN_FLIGHT: usize = 256;

/// Exposure schedule and the frames waiting to be published.
pub struct Exposure {
    period_ns: u64,
    latency_ns: u64,
    next_ns: Option<u64>,
    ring: Box<[(u64, SensorSample)]>,
    head: usize,
    len: usize,
    /// Frames dropped because the ring was full.
    pub dropped: u64,
}

impl Exposure {
    /// `rate_hz` > 0, `latency_ns` ≥ 0.
    pub fn new(rate_hz: f64, latency_ns: u64) -> Self {
        Self {
            period_ns: (1e9 / rate_hz).round() as u64,
            latency_ns,
            next_ns: None,
            ring: vec![(0, SensorSample::default()); MAX_IN_FLIGHT].into_boxed_slice(),
            head: 0,
            len: 0,
            dropped: 0,
        }
    }

    /// The period each frame states (`SensorSample::frame_period_ns`), ns.
    pub fn frame_period_ns(&self) -> u32 {
        u32::try_from(self.period_ns).unwrap_or(u32::MAX)
    }

    /// Whether the joint sample stamped `stamp_ns` is an exposure; advances
    /// the schedule when it is. A sample more than a period past the due
    /// instant (the arm stalled) restarts the schedule from it.
    pub fn is_exposure(&mut self, stamp_ns: u64) -> bool {
        let due = *self.next_ns.get_or_insert(stamp_ns);
        // Half a joint period of tolerance: a 1 kHz camera on a 1 kHz arm
        // exposes every sample even when their stamps jitter.
        if stamp_ns + self.period_ns.min(1_000_000) / 2 < due {
            return false;
        }
        let next = due + self.period_ns;
        self.next_ns = Some(if stamp_ns >= next {
            stamp_ns + self.period_ns
        } else {
            next
        });
        true
    }

    /// Queues a frame exposed at `stamp_ns`.
    pub fn push(&mut self, stamp_ns: u64, frame: SensorSample) {
        if self.len == self.ring.len() {
            self.dropped += 1;
            return;
        }
        let i = (self.head + self.len) % self.ring.len();
        self.ring[i] = (stamp_ns + self.latency_ns, frame);
        self.len += 1;
    }

    /// The oldest frame due at `now_ns`, if any (in exposure order).
    pub fn pop_due(&mut self, now_ns: u64) -> Option<SensorSample> {
        if self.len == 0 || self.ring[self.head].0 > now_ns {
            return None;
        }
        let frame = self.ring[self.head].1;
        self.head = (self.head + 1) % self.ring.len();
        self.len -= 1;
        Some(frame)
    }

    /// When the oldest queued frame is due.
    pub fn next_due_ns(&self) -> Option<u64> {
        (self.len > 0).then(|| self.ring[self.head].0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_30_hz_camera_on_a_1_khz_arm_exposes_every_33rd_or_34th_sample() {
        let mut e = Exposure::new(30.0, 0);
        let hits: Vec<u64> = (0..1000u64)
            .map(|k| 1_000 * MS + k * MS)
            .filter(|&t| e.is_exposure(t))
            .collect();
        assert_eq!(hits.len(), 30, "30 frames in 1 s: {hits:?}");
        for w in hits.windows(2) {
            let gap = (w[1] - w[0]) / MS;
            assert!((33..=34).contains(&gap), "frame gap {gap} ms");
        }
    }

    #[test]
    fn a_1_khz_camera_exposes_every_jittered_sample() {
        let mut e = Exposure::new(1000.0, 0);
        let jitter = [0, 300_000, 100_000, 450_000, 0, 200_000];
        let n = (0..600u64)
            .filter(|&k| e.is_exposure(k * MS + jitter[(k % 6) as usize]))
            .count();
        assert_eq!(n, 600, "every sample is a frame");
    }

    #[test]
    fn frames_are_published_after_the_latency_in_order() {
        let mut e = Exposure::new(100.0, 25 * MS);
        for k in 0..3u64 {
            let s = SensorSample {
                joint_seq: k + 1,
                ..Default::default()
            };
            e.push(k * 10 * MS, s);
        }
        assert!(e.pop_due(24 * MS).is_none(), "not before the latency");
        assert_eq!(e.pop_due(25 * MS).map(|s| s.joint_seq), Some(1));
        assert!(e.pop_due(25 * MS).is_none());
        assert_eq!(e.next_due_ns(), Some(35 * MS));
        assert_eq!(e.pop_due(60 * MS).map(|s| s.joint_seq), Some(2));
        assert_eq!(e.pop_due(60 * MS).map(|s| s.joint_seq), Some(3));
    }

    #[test]
    fn a_stalled_arm_restarts_the_schedule() {
        let mut e = Exposure::new(100.0, 0);
        assert!(e.is_exposure(0));
        assert!(!e.is_exposure(5 * MS));
        assert!(e.is_exposure(500 * MS), "the first sample after a stall");
        assert!(!e.is_exposure(505 * MS), "next due 10 ms after it");
        assert!(e.is_exposure(510 * MS));
    }
}
