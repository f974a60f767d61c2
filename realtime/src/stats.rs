//! Timing distributions: one HDR histogram shape (`hdrhistogram`, 1 ns ..
//! 60 s, 3 significant digits) for every latency the project measures, and
//! its summary (count, mean, min, p50, p90, p99, p99.9, max in ns), so that
//! `servoctl bench`, `viper-sim` and `transport-bench` report alike.

use hdrhistogram::Histogram;
use serde::Serialize;

/// Highest value tracked, ns (larger values are clamped to it by callers).
pub const HIGHEST_NS: u64 = 60_000_000_000;
/// Significant decimal digits kept by the histogram.
pub const SIGNIFICANT_DIGITS: u8 = 3;

/// A new empty histogram, 1 ns .. [`HIGHEST_NS`], [`SIGNIFICANT_DIGITS`].
pub fn new_histogram() -> Histogram<u64> {
    // The bounds are constants that satisfy hdrhistogram's preconditions
    // (low ≥ 1, high ≥ 2·low, digits ≤ 5), so construction cannot fail.
    match Histogram::new_with_bounds(1, HIGHEST_NS, SIGNIFICANT_DIGITS) {
        Ok(h) => h,
        Err(e) => unreachable!("constant histogram bounds rejected: {e:?}"),
    }
}

/// Summary of one distribution, ns. All zero when `count` is 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Distribution {
    pub count: u64,
    pub mean_ns: f64,
    pub min_ns: u64,
    pub p50_ns: u64,
    pub p90_ns: u64,
    pub p99_ns: u64,
    pub p99_9_ns: u64,
    pub max_ns: u64,
}

impl Distribution {
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self {
                count: 0,
                mean_ns: 0.0,
                min_ns: 0,
                p50_ns: 0,
                p90_ns: 0,
                p99_ns: 0,
                p99_9_ns: 0,
                max_ns: 0,
            };
        }
        Self {
            count: h.len(),
            mean_ns: h.mean(),
            min_ns: h.min(),
            p50_ns: h.value_at_quantile(0.5),
            p90_ns: h.value_at_quantile(0.9),
            p99_ns: h.value_at_quantile(0.99),
            p99_9_ns: h.value_at_quantile(0.999),
            max_ns: h.max(),
        }
    }

    /// The five reported quantiles in order (p50, p90, p99, p99.9, max).
    pub fn quantiles(&self) -> [u64; 5] {
        [
            self.p50_ns,
            self.p90_ns,
            self.p99_ns,
            self.p99_9_ns,
            self.max_ns,
        ]
    }
}

/// A duration in ns as µs for a table: one decimal below 100 µs, none above.
pub fn format_us(ns: u64) -> String {
    let v = ns as f64 / 1e3;
    if v >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_has_ordered_quantiles_and_the_exact_count() {
        let mut h = new_histogram();
        for v in 1..=10_000u64 {
            h.record(v * 100).expect("in range");
        }
        let d = Distribution::of(&h);
        assert_eq!(d.count, 10_000, "every value counted");
        let q = d.quantiles();
        assert!(q.windows(2).all(|w| w[0] <= w[1]), "ordered: {q:?}");
        assert!(
            (d.p50_ns as f64 - 500_000.0).abs() < 500.0,
            "median ≈ 500 µs, got {}",
            d.p50_ns
        );
        assert!(
            (d.p99_ns as f64 - 990_000.0).abs() < 1_000.0,
            "p99 ≈ 990 µs, got {}",
            d.p99_ns
        );
    }

    #[test]
    fn an_empty_distribution_is_all_zero() {
        let d = Distribution::of(&new_histogram());
        assert_eq!(d.count, 0, "nothing recorded");
        assert_eq!(d.quantiles(), [0; 5], "no quantiles");
    }
}
