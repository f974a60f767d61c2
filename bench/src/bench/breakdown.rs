//! The latency of one sample's answer, decomposed into the stages it
//! crosses, for one timing mode:
//!
//! | stage | from → to | measured by |
//! |---|---|---|
//! | `sample_to_read` | plant stamps the sample → servod drains it | telemetry `sample_read_ns − sample_stamp_ns` |
//! | `read_to_publish` | servod's read → its command published | telemetry `command_published_ns − sample_read_ns` |
//! | `publish_to_receipt` | command published → plant drains it | viper-sim (`--latency-out`) |
//! | `receipt_to_apply` | plant drains it → it takes effect | viper-sim |
//! | `end_to_end` | plant stamps the sample → the command answering it takes effect | viper-sim |
//!
//! servod's two stages count each sample once: at the first tick that used
//! it (a clock-driven tick that reuses a sample is not a new answer). The
//! phase is the tick's wake-up minus the stamp of its sample, over those
//! same ticks.

use super::stats::{histogram, Distribution};
use hdrhistogram::Histogram;
use realtime::stats::format_us as us;
use serde::Serialize;
use shm_types::{tick_cause, timing_mode, Telemetry};
use std::fmt::Write;

/// servod's side of the decomposition, accumulated from telemetry.
pub struct DaemonStages {
    pub sample_to_read: Histogram<u64>,
    pub read_to_publish: Histogram<u64>,
    pub phase: Histogram<u64>,
    pub sample_ticks: u64,
    pub deadline_ticks: u64,
    /// `timing_mode` seen last.
    pub mode: u32,
    prev_joint_seq: u64,
}

impl Default for DaemonStages {
    fn default() -> Self {
        Self {
            sample_to_read: histogram(),
            read_to_publish: histogram(),
            phase: histogram(),
            sample_ticks: 0,
            deadline_ticks: 0,
            mode: timing_mode::CLOCK,
            prev_joint_seq: 0,
        }
    }
}

impl DaemonStages {
    /// One telemetry record of the window.
    pub fn on_telemetry(&mut self, t: &Telemetry) {
        self.mode = t.timing_mode;
        match t.tick_cause {
            tick_cause::SAMPLE => self.sample_ticks += 1,
            _ => self.deadline_ticks += 1,
        }
        let first_use = t.joint_seq != 0 && t.joint_seq != self.prev_joint_seq;
        self.prev_joint_seq = t.joint_seq;
        if !first_use || t.sample_stamp_ns == 0 || t.sample_read_ns < t.sample_stamp_ns {
            return;
        }
        self.sample_to_read
            .saturating_record(t.sample_read_ns - t.sample_stamp_ns);
        self.read_to_publish
            .saturating_record(t.command_published_ns.saturating_sub(t.sample_read_ns));
        self.phase.saturating_record(t.phase_ns.max(0) as u64);
    }
}

/// The decomposition of one mode, as the JSON report carries it.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyBreakdown {
    /// `clock`, `locked`, `locked-hybrid` or `locked-spin` (from telemetry `timing_mode`).
    pub timing: String,
    /// When viper-sim applied commands (`arrival`, `tick`, `latch:US`).
    pub apply: Option<String>,
    pub sample_to_read_ns: Distribution,
    pub read_to_publish_ns: Distribution,
    pub publish_to_receipt_ns: Option<Distribution>,
    pub receipt_to_apply_ns: Option<Distribution>,
    /// Plant stamps the sample → plant receives the command.
    pub sample_to_receipt_ns: Distribution,
    /// Plant stamps the sample → the command takes effect.
    pub end_to_end_ns: Option<Distribution>,
    /// servod's wake-up − the stamp of the sample it answered.
    pub phase_ns: Distribution,
    /// Ticks started by a sample, and by their deadline (locked: fallbacks).
    pub sample_ticks: u64,
    pub deadline_ticks: u64,
    /// The bare loop's timer lateness in the same run (the floor).
    pub timer_floor_ns: Distribution,
}

impl LatencyBreakdown {
    fn rows(&self) -> [(&'static str, Option<&Distribution>); 7] {
        [
            ("sample → servod read", Some(&self.sample_to_read_ns)),
            ("read → command published", Some(&self.read_to_publish_ns)),
            (
                "published → plant receipt",
                self.publish_to_receipt_ns.as_ref(),
            ),
            ("receipt → applied", self.receipt_to_apply_ns.as_ref()),
            ("sample → plant receipt", Some(&self.sample_to_receipt_ns)),
            ("end to end (applied)", self.end_to_end_ns.as_ref()),
            ("bare-timer floor", Some(&self.timer_floor_ns)),
        ]
    }
}

/// The modes side by side: one row per stage, p50 / p99 / max per mode.
pub fn side_by_side(modes: &[&LatencyBreakdown]) -> String {
    let mut out = String::new();
    let _ = write!(out, "  {:<28}", "µs (p50 / p99 / max)");
    for m in modes {
        let _ = write!(out, "{:>30}", m.timing);
    }
    let _ = writeln!(out);
    let n_rows = modes.first().map_or(0, |m| m.rows().len());
    for i in 0..n_rows {
        let _ = write!(out, "  {:<28}", modes[0].rows()[i].0);
        for m in modes {
            let cell = match m.rows()[i].1 {
                Some(d) if d.count > 0 => {
                    let q = d.quantiles();
                    format!("{} / {} / {}", us(q[0]), us(q[2]), us(q[4]))
                }
                _ => "—".into(),
            };
            let _ = write!(out, "{cell:>30}");
        }
        let _ = writeln!(out);
    }
    let _ = write!(out, "  {:<28}", "ticks on sample / deadline");
    for m in modes {
        let _ = write!(
            out,
            "{:>30}",
            format!("{} / {}", m.sample_ticks, m.deadline_ticks)
        );
    }
    let _ = writeln!(out);
    out
}

/// The name of a `timing_mode` code, as the report spells it.
pub fn mode_name(code: u32) -> String {
    timing_mode::name(code).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn telemetry(joint_seq: u64, stamp: u64, read: u64, published: u64) -> Telemetry {
        Telemetry {
            timing_mode: timing_mode::LOCKED,
            tick_cause: tick_cause::SAMPLE,
            joint_seq,
            sample_stamp_ns: stamp,
            sample_read_ns: read,
            command_published_ns: published,
            phase_ns: (read - stamp) as i64,
            ..Telemetry::default()
        }
    }

    #[test]
    fn each_sample_counts_once_at_its_first_use() {
        let mut d = DaemonStages::default();
        d.on_telemetry(&telemetry(1, 1_000, 21_000, 33_000));
        d.on_telemetry(&telemetry(1, 1_000, 1_001_000, 1_012_000));
        d.on_telemetry(&telemetry(2, 1_001_000, 1_021_000, 1_030_000));
        assert_eq!(
            d.sample_to_read.len(),
            2,
            "the reused sample is not a new answer"
        );
        assert_eq!(d.sample_ticks, 3, "every tick's cause is counted");
        assert_eq!(
            d.sample_to_read.max() / 1_000,
            20,
            "20 µs from stamp to read"
        );
        let p = d.read_to_publish.value_at_quantile(1.0);
        assert!(
            (11_900..=12_100).contains(&p),
            "12 µs from read to publish, got {p}"
        );
    }
}
