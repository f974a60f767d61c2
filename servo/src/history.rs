//! The joint history: the last [`HISTORY_CAPACITY`] joint samples (seq,
//! stamp, q) in a fixed ring, so that a camera sample exposed tens of ms
//! ago is paired with the joint state of its exposure instant (by the joint
//! seq it names, or by interpolating q at its stamp when it comes from a
//! camera process of its own). Nothing allocates after `new`.

use kinematics::MAX_DOF;

/// Samples kept: 512 ms at 1 kHz, so a camera at 10 Hz with 3 missed
/// frames (300 ms) and 100 ms of latency is still paired.
pub const HISTORY_CAPACITY: usize = 512;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Entry {
    seq: u64,
    stamp_ns: u64,
    q: [f64; MAX_DOF],
}

/// Why no joint state could be given for an instant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum HistoryError {
    #[error("no joint sample yet")]
    Empty,
    /// The instant is older than the oldest sample kept.
    #[error("the instant is older than the joint history")]
    TooOld,
    /// No sample of that seq is kept.
    #[error("no joint sample of that seq in the history")]
    UnknownSeq,
}

/// A ring of joint samples in stamp order.
pub struct JointHistory {
    ring: Box<[Entry]>,
    /// Index of the next write; `len` entries before it are valid.
    head: usize,
    len: usize,
    dof: usize,
}

impl Default for JointHistory {
    fn default() -> Self {
        Self::new()
    }
}

impl JointHistory {
    pub fn new() -> Self {
        Self {
            ring: vec![Entry::default(); HISTORY_CAPACITY].into_boxed_slice(),
            head: 0,
            len: 0,
            dof: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Entry `k` from the oldest (k < len).
    fn get(&self, k: usize) -> &Entry {
        let cap = self.ring.len();
        &self.ring[(self.head + cap - self.len + k) % cap]
    }

    fn newest(&self) -> Option<&Entry> {
        (self.len > 0).then(|| self.get(self.len - 1))
    }

    /// Appends a joint sample. The same sample again (a loop holding it over
    /// several ticks) is kept once; a stamp going back in time or another
    /// number of joints (a plant restarted) starts the history anew.
    pub fn push(&mut self, seq: u64, stamp_ns: u64, q: &[f64]) {
        let n = q.len().min(MAX_DOF);
        if let Some(last) = self.newest() {
            if last.seq == seq && last.stamp_ns == stamp_ns {
                return;
            }
            if stamp_ns < last.stamp_ns || n != self.dof {
                self.clear();
            }
        }
        self.dof = n;
        let mut e = Entry {
            seq,
            stamp_ns,
            q: [0.0; MAX_DOF],
        };
        e.q[..n].copy_from_slice(&q[..n]);
        let cap = self.ring.len();
        self.ring[self.head] = e;
        self.head = (self.head + 1) % cap;
        self.len = (self.len + 1).min(cap);
    }

    /// q of the sample of `seq` into `out` (its first `dof` values).
    pub fn by_seq(&self, seq: u64, out: &mut [f64]) -> Result<(), HistoryError> {
        if self.len == 0 {
            return Err(HistoryError::Empty);
        }
        let e = (0..self.len)
            .rev()
            .map(|k| self.get(k))
            .find(|e| e.seq == seq)
            .ok_or(HistoryError::UnknownSeq)?;
        self.copy_q(&e.q, out);
        Ok(())
    }

    /// q at `stamp_ns` into `out`, interpolated linearly between the two
    /// samples around it. An instant after the newest sample gets the newest
    /// q (the best knowledge; stamps from the future are refused upstream).
    pub fn at(&self, stamp_ns: u64, out: &mut [f64]) -> Result<(), HistoryError> {
        let newest = self.newest().ok_or(HistoryError::Empty)?;
        if stamp_ns >= newest.stamp_ns {
            self.copy_q(&newest.q, out);
            return Ok(());
        }
        if stamp_ns < self.get(0).stamp_ns {
            return Err(HistoryError::TooOld);
        }
        // First entry stamped after the instant (exists: newest is).
        let (mut lo, mut hi) = (0, self.len - 1);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if self.get(mid).stamp_ns > stamp_ns {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        let (a, b) = (self.get(lo - 1), self.get(lo));
        let w = (stamp_ns - a.stamp_ns) as f64 / (b.stamp_ns - a.stamp_ns) as f64;
        for (i, o) in out.iter_mut().enumerate().take(self.dof) {
            *o = a.q[i] + w * (b.q[i] - a.q[i]);
        }
        Ok(())
    }

    fn copy_q(&self, q: &[f64; MAX_DOF], out: &mut [f64]) {
        let n = self.dof.min(out.len());
        out[..n].copy_from_slice(&q[..n]);
    }

    /// Number of joints of the samples kept.
    pub fn dof(&self) -> usize {
        self.dof
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// q_i(t) = i + t[ms], one sample per ms from `t0_ms`.
    fn linear(from_ms: u64, to_ms: u64) -> JointHistory {
        let mut h = JointHistory::new();
        for t in from_ms..to_ms {
            let q: Vec<f64> = (0..6).map(|i| i as f64 + t as f64).collect();
            h.push(t + 1, t * 1_000_000, &q);
        }
        h
    }

    #[test]
    fn q_between_two_samples_is_interpolated_linearly() {
        let h = linear(0, 100);
        let mut q = [0.0; 6];
        h.at(41_250_000, &mut q).expect("inside the history");
        for (i, v) in q.iter().enumerate() {
            let want = i as f64 + 41.25;
            assert!((v - want).abs() < 1e-12, "joint {i}: {v} ≠ {want}");
        }
        h.at(7_000_000, &mut q).expect("on a sample");
        assert_eq!(q[2], 9.0, "a stamp on a sample gives that sample");
    }

    #[test]
    fn an_instant_before_the_oldest_sample_kept_is_too_old() {
        let h = linear(0, 1000);
        assert_eq!(h.len(), HISTORY_CAPACITY, "a full ring keeps its capacity");
        let mut q = [0.0; 6];
        let oldest_ms = 1000 - HISTORY_CAPACITY as u64;
        assert_eq!(
            h.at((oldest_ms - 1) * 1_000_000, &mut q),
            Err(HistoryError::TooOld),
            "overwritten samples are gone"
        );
        h.at(oldest_ms * 1_000_000, &mut q)
            .expect("the oldest kept");
        assert_eq!(q[0], oldest_ms as f64, "q of the oldest sample");
    }

    #[test]
    fn an_instant_after_the_newest_sample_gets_the_newest_q() {
        let h = linear(0, 10);
        let mut q = [0.0; 6];
        h.at(50_000_000, &mut q).expect("newest");
        assert_eq!(q[1], 10.0, "newest sample: t = 9 ms, q_1 = 1 + 9");
    }

    #[test]
    fn a_sample_is_found_by_its_seq_and_an_unknown_seq_is_an_error() {
        let h = linear(0, 600);
        let mut q = [0.0; 6];
        h.by_seq(501, &mut q).expect("kept");
        assert_eq!(q[0], 500.0, "seq 501 is t = 500 ms");
        assert_eq!(h.by_seq(3, &mut q), Err(HistoryError::UnknownSeq));
        assert_eq!(
            JointHistory::new().at(0, &mut q),
            Err(HistoryError::Empty),
            "nothing pushed"
        );
    }

    #[test]
    fn a_held_sample_is_kept_once_and_a_stamp_back_in_time_restarts_the_history() {
        let mut h = linear(0, 10);
        h.push(10, 9_000_000, &[0.0; 6]);
        assert_eq!(h.len(), 10, "same seq and stamp: not pushed again");
        h.push(1, 1_000_000, &[5.0; 6]);
        assert_eq!(h.len(), 1, "a restarted plant: history anew");
        h.push(2, 2_000_000, &[5.0; 7]);
        assert_eq!((h.len(), h.dof()), (1, 7), "another robot: anew");
    }
}
