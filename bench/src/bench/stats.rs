//! Distributions of the benchmark: HDR histograms (`hdrhistogram`, 3
//! significant digits, 1 ns .. 60 s) and their summaries (count, mean, min,
//! p50, p90, p99, p99.9, max in ns), and the CSV files of `--csv DIR`.

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use std::io::Write;
use std::path::Path;

/// A new empty histogram with the same bounds as the plant's.
pub fn histogram() -> Histogram<u64> {
    sim_plant::latency::new_histogram()
}

pub use realtime::stats::Distribution;

/// `a / b`, `None` when `b` is zero (or either is empty).
pub fn ratio(a: u64, b: u64) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

/// A named histogram, as written by `--csv` and drawn by `--plot`.
#[derive(Clone, Copy)]
pub struct Named<'a> {
    /// File-name friendly name, e.g. `end_to_end_latency`.
    pub name: &'static str,
    /// Legend text.
    pub label: &'static str,
    pub hist: &'a Histogram<u64>,
}

impl<'a> Named<'a> {
    pub fn new(name: &'static str, label: &'static str, hist: &'a Histogram<u64>) -> Self {
        Self { name, label, hist }
    }
}

/// Writes `<dir>/<name>.csv` for every histogram (one row per recorded
/// bucket: value, count, cumulative count, percentile) and
/// `<dir>/summary.csv` (one row per histogram).
pub fn write_csv(dir: &Path, hists: &[Named<'_>]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("--csv {}", dir.display()))?;
    let mut summary =
        String::from("name,count,mean_ns,min_ns,p50_ns,p90_ns,p99_ns,p99_9_ns,max_ns\n");
    for h in hists {
        let path = dir.join(format!("{}.csv", h.name));
        let mut out = std::io::BufWriter::new(
            std::fs::File::create(&path)
                .with_context(|| format!("--csv: cannot create {}", path.display()))?,
        );
        writeln!(out, "value_ns,count,cumulative_count,percentile")?;
        let total = h.hist.len().max(1) as f64;
        let mut cumulative = 0u64;
        for v in h.hist.iter_recorded() {
            cumulative += v.count_at_value();
            writeln!(
                out,
                "{},{},{},{:.6}",
                v.value_iterated_to(),
                v.count_at_value(),
                cumulative,
                100.0 * cumulative as f64 / total
            )?;
        }
        out.flush()?;
        let d = Distribution::of(h.hist);
        summary.push_str(&format!(
            "{},{},{:.1},{},{},{},{},{},{}\n",
            h.name,
            d.count,
            d.mean_ns,
            d.min_ns,
            d.p50_ns,
            d.p90_ns,
            d.p99_ns,
            d.p99_9_ns,
            d.max_ns
        ));
    }
    let path = dir.join("summary.csv");
    std::fs::write(&path, summary)
        .with_context(|| format!("--csv: cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ratio_by_zero_is_none() {
        assert_eq!(ratio(3, 0), None, "no baseline");
        assert_eq!(ratio(3, 2), Some(1.5), "3 / 2");
    }

    #[test]
    fn csv_files_hold_every_bucket_and_a_summary_row() {
        let dir = std::env::temp_dir().join(format!("servoctl-csv-test-{}", std::process::id()));
        let mut h = histogram();
        for v in [1_000u64, 1_000, 2_000, 50_000] {
            h.record(v).expect("in range");
        }
        write_csv(
            &dir,
            &[Named {
                name: "x",
                label: "x",
                hist: &h,
            }],
        )
        .expect("writes");
        let x = std::fs::read_to_string(dir.join("x.csv")).expect("x.csv");
        let rows: Vec<&str> = x.lines().collect();
        assert_eq!(rows.len(), 4, "header + 3 distinct buckets: {x}");
        assert!(
            rows[3].ends_with(",4,100.000000"),
            "last row reaches 100 %: {x}"
        );
        let s = std::fs::read_to_string(dir.join("summary.csv")).expect("summary.csv");
        assert!(
            s.lines().nth(1).is_some_and(|l| l.starts_with("x,4,")),
            "{s}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
