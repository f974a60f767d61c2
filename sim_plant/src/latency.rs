//! Latency histograms of the plant (HDR histograms, `hdrhistogram` crate:
//! 3 significant digits from 1 ns to 60 s) and their export as JSON.
//!
//! The histogram is allocated once; `record` allocates nothing (values past
//! the highest trackable one are clamped, never resized). `export` turns it
//! into a `HistogramExport` — the recorded buckets as (value, count) pairs —
//! that a reader re-records into an identical HDR histogram
//! (`HistogramExport::to_histogram`).

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

pub use realtime::stats::{new_histogram, HIGHEST_NS, SIGNIFICANT_DIGITS};

/// Summary of recorded latencies, µs (NaN when empty).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencySummary {
    pub count: u64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

/// Latency histogram (ns values).
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    hist: Histogram<u64>,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    pub fn new() -> Self {
        Self {
            hist: new_histogram(),
        }
    }

    /// Records one latency, ns (clamped to `HIGHEST_NS`). Allocates nothing.
    pub fn record(&mut self, latency_ns: u64) {
        self.hist.saturating_record(latency_ns);
    }

    /// Forgets every recorded value (keeps the buckets; allocates nothing).
    pub fn reset(&mut self) {
        self.hist.reset();
    }

    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// The underlying HDR histogram.
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.hist
    }

    /// Value at quantile `p` (0..1), µs; NaN when empty.
    pub fn quantile_us(&self, p: f64) -> f64 {
        if self.hist.is_empty() {
            return f64::NAN;
        }
        self.hist.value_at_quantile(p.clamp(0.0, 1.0)) as f64 / 1e3
    }

    pub fn summary(&self) -> LatencySummary {
        let max_us = if self.hist.is_empty() {
            f64::NAN
        } else {
            self.hist.max() as f64 / 1e3
        };
        LatencySummary {
            count: self.count(),
            p50_us: self.quantile_us(0.5),
            p90_us: self.quantile_us(0.9),
            p99_us: self.quantile_us(0.99),
            p999_us: self.quantile_us(0.999),
            max_us,
        }
    }

    /// The recorded buckets, for a file or a message.
    pub fn export(&self) -> HistogramExport {
        HistogramExport::from_histogram(&self.hist)
    }
}

/// An HDR histogram as JSON: every non-empty bucket as `[value_ns, count]`
/// (the bucket's highest equivalent value), plus the exact min, max and count.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct HistogramExport {
    pub count: u64,
    pub min_ns: u64,
    pub max_ns: u64,
    pub significant_digits: u8,
    /// `[value_ns, count]` pairs in increasing value.
    pub buckets: Vec<[u64; 2]>,
}

impl HistogramExport {
    pub fn from_histogram(h: &Histogram<u64>) -> Self {
        let empty = h.is_empty();
        Self {
            count: h.len(),
            min_ns: if empty { 0 } else { h.min() },
            max_ns: if empty { 0 } else { h.max() },
            significant_digits: h.sigfig(),
            buckets: h
                .iter_recorded()
                .map(|v| [v.value_iterated_to(), v.count_at_value()])
                .collect(),
        }
    }

    /// Re-records the buckets into a histogram with the plant's bounds. The
    /// bucket values are the highest equivalent values, so every count lands
    /// in the bucket it came from (HDR's `max()` is reported the same way).
    pub fn to_histogram(&self) -> Histogram<u64> {
        let mut h = new_histogram();
        for &[value, count] in &self.buckets {
            h.saturating_record_n(value, count);
        }
        h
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
            (s.p50_us - 50.5).abs() < 0.05,
            "median 50.5 µs to 3 digits, got {}",
            s.p50_us
        );
        assert!(
            (s.p99_us - 99.5).abs() < 0.1,
            "p99 is the largest regular value, got {}",
            s.p99_us
        );
        assert!(
            s.p50_us <= s.p90_us && s.p90_us <= s.p99_us && s.p99_us <= s.p999_us,
            "quantiles are ordered: {s:?}"
        );
        assert!(
            (s.max_us - 50_000.0).abs() < 50.0,
            "the outlier is kept to 3 digits, got {}",
            s.max_us
        );
    }

    #[test]
    fn an_exported_histogram_reads_back_with_the_same_quantiles() {
        let mut h = LatencyHistogram::new();
        for k in 1..=5_000u64 {
            h.record(k * 373 % 2_000_000 + 7);
        }
        h.record(123_456_789);
        let json = serde_json::to_string(&h.export()).expect("serializes");
        let back: HistogramExport = serde_json::from_str(&json).expect("parses");
        let r = back.to_histogram();
        assert_eq!(r.len(), h.count(), "same count");
        assert_eq!(r.max(), h.histogram().max(), "same max");
        for q in [0.5, 0.9, 0.99, 0.999] {
            assert_eq!(
                r.value_at_quantile(q),
                h.histogram().value_at_quantile(q),
                "same value at quantile {q}"
            );
        }
    }

    #[test]
    fn reset_forgets_the_recorded_values() {
        let mut h = LatencyHistogram::new();
        h.record(1_000);
        h.reset();
        assert_eq!(h.count(), 0, "empty after reset");
        assert!(h.summary().p50_us.is_nan(), "no median without values");
    }

    #[test]
    fn values_beyond_the_range_are_clamped_not_lost() {
        let mut h = LatencyHistogram::new();
        h.record(u64::MAX);
        assert_eq!(h.count(), 1, "the value is counted");
        assert!(
            h.histogram().max() >= HIGHEST_NS,
            "clamped to the highest trackable value"
        );
    }
}
