//! A fixed-bucket latency histogram (1 µs buckets up to 20 ms, one overflow
//! bucket): allocated once, `record` allocates nothing.

/// Bucket width, ns.
const BUCKET_NS: u64 = 1_000;
/// Number of 1 µs buckets; larger values land in the overflow bucket.
const N_BUCKETS: usize = 20_000;

/// Summary of recorded latencies, µs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencySummary {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// Latency histogram.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    buckets: Vec<u64>,
    overflow: u64,
    count: u64,
    max_ns: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    pub fn new() -> Self {
        Self {
            buckets: vec![0; N_BUCKETS],
            overflow: 0,
            count: 0,
            max_ns: 0,
        }
    }

    /// Records one latency, ns.
    pub fn record(&mut self, latency_ns: u64) {
        let i = (latency_ns / BUCKET_NS) as usize;
        match self.buckets.get_mut(i) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(latency_ns);
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// Upper edge of the bucket holding quantile `p` (0..1), µs; the
    /// maximum when it falls in the overflow bucket.
    pub fn quantile_us(&self, p: f64) -> f64 {
        if self.count == 0 {
            return f64::NAN;
        }
        let rank = ((p.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, b) in self.buckets.iter().enumerate() {
            seen += b;
            if seen >= rank {
                let edge = ((i as u64 + 1) * BUCKET_NS).min(self.max_ns);
                return edge as f64 / 1e3;
            }
        }
        self.max_ns as f64 / 1e3
    }

    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            count: self.count,
            p50_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            max_us: if self.count == 0 {
                f64::NAN
            } else {
                self.max_ns as f64 / 1e3
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_from_the_recorded_distribution() {
        let mut h = LatencyHistogram::new();
        for k in 0..100u64 {
            h.record(k * 1_000 + 500);
        }
        h.record(50_000_000);
        let s = h.summary();
        assert_eq!(s.count, 101, "every value counted");
        assert!(
            (s.p50_us - 51.0).abs() < 1e-9,
            "median bucket edge 51 µs, got {}",
            s.p50_us
        );
        assert!(
            (s.p99_us - 100.0).abs() < 1e-9,
            "p99 in the last bucket, got {}",
            s.p99_us
        );
        assert_eq!(
            s.max_us, 50_000.0,
            "the overflowing maximum is kept exactly"
        );
    }
}
