//! The result of `servoctl bench`: one serde struct (`BenchReport`, the
//! `--json` document, units in the field names), its text table, and the
//! warnings printed after the results, each with a remedy.

use super::machine::{Machine, RtState};
use super::stats::Distribution;
use super::svd::SvdReport;
use realtime::stats::format_us as us;
use serde::Serialize;
use std::fmt::Write;

/// `schema` of the JSON document.
pub const SCHEMA: &str = "servoctl-bench/2";

/// The whole benchmark result.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub schema: &'static str,
    pub config: BenchConfig,
    pub machine: MachineReport,
    /// Plant stamps a sample → plant receives the command computed from it.
    pub end_to_end_latency_ns: Distribution,
    /// "viper-sim" (its own histogram) or "servoctl" (reconstructed, --attach).
    pub end_to_end_measured_by: &'static str,
    /// The timing mode measured and its latency, stage by stage.
    pub latency: super::breakdown::LatencyBreakdown,
    /// Control tick compute time (telemetry `compute_ns`).
    pub compute_ns: Distribution,
    /// Whole tick: read, compute, publish, requests (telemetry `tick_ns`).
    pub tick_ns: Distribution,
    /// Wake-up time − deadline (telemetry `wake_jitter_ns`, negatives as 0).
    pub wake_jitter_ns: Distribution,
    /// Time between consecutive ticks' wake-ups.
    pub period_ns: Distribution,
    pub rate: RateReport,
    /// Ticks whose work ended after the next deadline, plus deadlines skipped.
    pub missed_deadlines: u64,
    pub samples: SampleReport,
    pub telemetry: TelemetryReport,
    pub baselines: Baselines,
    /// The plant's own figures (absent with --attach).
    pub plant: Option<PlantFigures>,
    pub warnings: Vec<String>,
}

/// What was measured, and how.
#[derive(Debug, Clone, Serialize)]
pub struct BenchConfig {
    pub scheme: String,
    /// "ibvs" or "pbvs".
    pub task: String,
    /// Target points (None: the plant's scene as it is).
    pub points: Option<usize>,
    /// Rows of the main task (2 × points for IBVS, 6 for PBVS), when known.
    pub features: Option<usize>,
    pub duration_s: f64,
    pub warmup_s: f64,
    pub namespace: String,
    /// True when servoctl attached to a running pair instead of starting one.
    pub attached: bool,
    pub rt_priority: Option<i32>,
    pub cpu: Option<usize>,
    pub lock_memory: bool,
    pub spin_us: Option<u64>,
}

/// The machine and the real-time options each process got.
#[derive(Debug, Clone, Serialize)]
pub struct MachineReport {
    #[serde(flatten)]
    pub machine: Machine,
    /// servod's `status` (`rt_requested` / `rt_granted`).
    pub servod_rt: RtState,
    /// viper-sim's run report (absent with --attach).
    pub viper_sim_rt: Option<RtState>,
    /// The bare loop's thread in servoctl.
    pub bench_rt: RtState,
}

/// The achieved rate over the window.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RateReport {
    pub ticks: u64,
    pub window_s: f64,
    /// 1 / servod's period, Hz.
    pub nominal_rate_hz: f64,
    /// Mean rate from the telemetry stamps, Hz (3 decimals).
    pub rate_hz: f64,
    pub mean_period_ns: f64,
    /// Drift of the deadline grid over the window (0: absolute deadlines, no drift).
    pub deadline_drift_ns: i64,
    /// |rate − nominal| ≤ 1 % (reported, not a pass/fail).
    pub within_1_percent: bool,
}

/// Plant samples as the daemon used them.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SampleReport {
    /// Plant samples no command was computed from.
    pub skipped: u64,
    /// Commands computed from the same sample as the previous one.
    pub reused: u64,
    /// Ticks with a stale sample (older than the allowed age): zero velocity.
    pub stale_ticks: u64,
    /// Ticks with any fault.
    pub fault_ticks: u64,
    /// Commands servoctl observed, and those it missed (not counted above).
    pub commands_observed: u64,
    pub commands_missed_by_servoctl: u64,
}

/// Telemetry records of the window.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TelemetryReport {
    pub received: u64,
    /// Records published in the window that servoctl never received.
    pub dropped: u64,
}

/// Baselines measured in the same run.
#[derive(Debug, Clone, Serialize)]
pub struct Baselines {
    pub timer_floor: FloorReport,
    /// `--compare-svd` (absent otherwise).
    pub compare_svd: Option<SvdReport>,
}

/// The bare 1 ms loop beside the run.
#[derive(Debug, Clone, Serialize)]
pub struct FloorReport {
    pub wake_jitter_ns: Distribution,
    pub missed_deadlines: u64,
    /// servod's wake-up jitter / the bare loop's, at p99 and max.
    pub jitter_ratio_p99: Option<f64>,
    pub jitter_ratio_max: Option<f64>,
}

/// viper-sim's own view of the window.
#[derive(Debug, Clone, Serialize)]
pub struct PlantFigures {
    pub ticks: u64,
    pub missed_deadlines: u64,
    pub wake_late_ns: Distribution,
    pub watchdog_trips: u64,
    pub commands_applied: u64,
}

/// Rounds to 3 decimals (the rate is reported in mHz resolution).
pub fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn ratio_text(r: Option<f64>) -> String {
    r.map_or("n/a".into(), |r| format!("{r:.2}×"))
}

fn row(out: &mut String, label: &str, d: &Distribution) {
    let q = d.quantiles();
    let _ = writeln!(
        out,
        "  {label:<26}{:>9}{:>9}{:>9}{:>9}{:>9}{:>10}",
        us(q[0]),
        us(q[1]),
        us(q[2]),
        us(q[3]),
        us(q[4]),
        d.count
    );
}

impl BenchReport {
    /// The human table (warnings last).
    pub fn text(&self) -> String {
        let c = &self.config;
        let m = &self.machine;
        let mut out = String::new();
        let features = c.features.map_or("?".into(), |f| f.to_string());
        let _ = writeln!(
            out,
            "servod bench, timing {}: scheme {}, task {}, {} features, {:.1} s window on namespace {}{}",
            self.latency.timing,
            c.scheme,
            c.task,
            features,
            c.duration_s,
            c.namespace,
            if c.attached { " (attached)" } else { "" }
        );
        let _ = writeln!(
            out,
            "machine: {}, {} cores, kernel {}{}",
            m.machine.cpu_model,
            m.machine.cores,
            m.machine.kernel,
            if m.machine.preempt_rt {
                " (PREEMPT_RT)"
            } else {
                " (not PREEMPT_RT)"
            }
        );
        let _ = writeln!(out, "servod:    {}", m.servod_rt.text());
        if let Some(p) = &m.viper_sim_rt {
            let _ = writeln!(out, "viper-sim: {}", p.text());
        }
        let _ = writeln!(out, "bare loop: {}", m.bench_rt.text());
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "  {:<26}{:>9}{:>9}{:>9}{:>9}{:>9}{:>10}",
            "µs", "p50", "p90", "p99", "p99.9", "max", "count"
        );
        row(
            &mut out,
            &format!("end-to-end ({})", self.end_to_end_measured_by),
            &self.end_to_end_latency_ns,
        );
        row(&mut out, "tick compute", &self.compute_ns);
        row(&mut out, "whole tick", &self.tick_ns);
        row(&mut out, "wake-up jitter (servod)", &self.wake_jitter_ns);
        let f = &self.baselines.timer_floor;
        row(&mut out, "wake-up jitter (bare loop)", &f.wake_jitter_ns);
        row(&mut out, "period", &self.period_ns);
        if let Some(p) = &self.plant {
            row(&mut out, "plant wake-up lateness", &p.wake_late_ns);
        }
        let _ = writeln!(out);
        let r = &self.rate;
        let _ = writeln!(
            out,
            "rate {:.3} Hz (mean period {:.3} µs, {} ticks in {:.3} s); deadline drift {} ns",
            r.rate_hz,
            r.mean_period_ns / 1e3,
            r.ticks,
            r.window_s,
            r.deadline_drift_ns
        );
        let s = &self.samples;
        let _ = writeln!(
            out,
            "missed deadlines {} (bare loop {}); samples: {} skipped, {} reused, {} stale ticks, {} fault ticks; telemetry dropped {}",
            self.missed_deadlines,
            f.missed_deadlines,
            s.skipped,
            s.reused,
            s.stale_ticks,
            s.fault_ticks,
            self.telemetry.dropped
        );
        let _ = writeln!(
            out,
            "servod jitter / bare loop: p99 {}, max {}",
            ratio_text(f.jitter_ratio_p99),
            ratio_text(f.jitter_ratio_max)
        );
        if let Some(svd) = &self.baselines.compare_svd {
            let _ = writeln!(
                out,
                "\ncompare-svd (classic, {} rows, {} inputs × {}):",
                svd.task_rows, svd.inputs, svd.repeats
            );
            row(&mut out, "faer (no alloc)", &svd.faer_ns);
            row(&mut out, "nalgebra DMatrix", &svd.nalgebra_ns);
            let _ = writeln!(
                out,
                "nalgebra / faer: p50 {}, p99 {}; commands agree to {:.1e} rad/s",
                ratio_text(svd.ratio_nalgebra_over_faer_p50),
                ratio_text(svd.ratio_nalgebra_over_faer_p99),
                svd.max_abs_diff_rad_s
            );
        }
        if !self.warnings.is_empty() {
            let _ = writeln!(out);
            for w in &self.warnings {
                let _ = writeln!(out, "warning: {w}");
            }
        }
        out
    }
}

/// What the warnings are decided from.
pub struct WarningInputs<'a> {
    pub config: &'a BenchConfig,
    pub machine: &'a MachineReport,
    pub rate: &'a RateReport,
    pub telemetry_dropped: u64,
    pub missed_deadlines: u64,
    pub stale_ticks: u64,
}

/// The warnings, each with a remedy.
pub fn warnings(w: &WarningInputs<'_>) -> Vec<String> {
    let mut out = Vec::new();
    let c = w.config;
    let refused = |who: &str, rt: &RtState, out: &mut Vec<String>| {
        if rt.requested.sched_fifo && !rt.granted.sched_fifo {
            out.push(format!(
                "SCHED_FIFO refused for {who}: run with CAP_SYS_NICE (e.g. `sudo setcap cap_sys_nice+ep {who}`) or raise the rtprio limit (`ulimit -r`)"
            ));
        }
        if rt.requested.mlockall && !rt.granted.mlockall {
            out.push(format!(
                "mlockall refused for {who}: raise `ulimit -l` (memlock) or grant CAP_IPC_LOCK"
            ));
        }
        if rt.requested.affinity && !rt.granted.affinity {
            out.push(format!(
                "CPU affinity refused for {who}: check --cpu against the CPUs this process may use (`taskset -p $$`)"
            ));
        }
    };
    refused("servod", &w.machine.servod_rt, &mut out);
    if let Some(p) = &w.machine.viper_sim_rt {
        refused("viper-sim", p, &mut out);
    }
    refused("servoctl (bare loop)", &w.machine.bench_rt, &mut out);
    if c.rt_priority.is_none() {
        out.push(
            "no --rt-priority: every loop ran under SCHED_OTHER; for real-time figures use --rt-priority 80 --lock-memory (with CAP_SYS_NICE and CAP_IPC_LOCK)"
                .into(),
        );
    }
    if !w.machine.machine.preempt_rt {
        out.push(
            "the kernel is not PREEMPT_RT: expect millisecond tails from the timer itself (compare with the bare loop); boot a PREEMPT_RT kernel for hard real-time figures"
                .into(),
        );
    }
    if !w.rate.within_1_percent {
        out.push(format!(
            "the rate {:.3} Hz is more than 1 % off {:.0} Hz: the machine is loaded or the loop overran; close other work, or use --rt-priority and --cpu",
            w.rate.rate_hz, w.rate.nominal_rate_hz
        ));
    }
    if w.missed_deadlines > 0 {
        out.push(format!(
            "{} missed deadlines: a tick ended after the next deadline; isolate a CPU for servod (--cpu, isolcpus) and raise its priority",
            w.missed_deadlines
        ));
    }
    if w.stale_ticks > 0 {
        out.push(format!(
            "{} ticks ran on a stale sample (zero velocity): the plant or the daemon was descheduled longer than max_sample_age_ms",
            w.stale_ticks
        ));
    }
    if w.telemetry_dropped > 0 {
        out.push(format!(
            "servoctl missed {} telemetry records: the tick distributions miss those ticks; run the benchmark on a less loaded machine",
            w.telemetry_dropped
        ));
    }
    if c.attached {
        out.push(
            "--attach: the end-to-end latency is reconstructed by servoctl from the streams (the plant's own histogram needs a pair started by servoctl bench)"
                .into(),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::machine::RtState;

    fn inputs_with<'a>(
        config: &'a BenchConfig,
        machine: &'a MachineReport,
        rate: &'a RateReport,
    ) -> WarningInputs<'a> {
        WarningInputs {
            config,
            machine,
            rate,
            telemetry_dropped: 0,
            missed_deadlines: 0,
            stale_ticks: 0,
        }
    }

    fn config() -> BenchConfig {
        BenchConfig {
            scheme: "classic".into(),
            task: "ibvs".into(),
            points: None,
            features: Some(8),
            duration_s: 1.0,
            warmup_s: 0.5,
            namespace: "x".into(),
            attached: false,
            rt_priority: Some(80),
            cpu: None,
            lock_memory: false,
            spin_us: None,
        }
    }

    fn machine(servod: RtState) -> MachineReport {
        MachineReport {
            machine: Machine {
                cpu_model: "cpu".into(),
                cores: 2,
                kernel: "6".into(),
                preempt_rt: true,
            },
            servod_rt: servod,
            viper_sim_rt: None,
            bench_rt: RtState::from_bits(0, 0),
        }
    }

    fn rate(hz: f64) -> RateReport {
        RateReport {
            ticks: 1000,
            window_s: 1.0,
            nominal_rate_hz: 1000.0,
            rate_hz: hz,
            mean_period_ns: 1e9 / hz,
            deadline_drift_ns: 0,
            within_1_percent: (hz - 1000.0).abs() <= 10.0,
        }
    }

    #[test]
    fn a_refused_sched_fifo_is_warned_with_its_remedy() {
        let (c, m, r) = (config(), machine(RtState::from_bits(1, 0)), rate(1000.0));
        let w = warnings(&inputs_with(&c, &m, &r));
        assert!(
            w.iter()
                .any(|x| x.contains("SCHED_FIFO refused for servod") && x.contains("CAP_SYS_NICE")),
            "{w:?}"
        );
    }

    #[test]
    fn a_healthy_run_on_an_rt_kernel_has_no_warning() {
        let (c, m, r) = (config(), machine(RtState::from_bits(1, 1)), rate(1000.0));
        let w = warnings(&inputs_with(&c, &m, &r));
        assert!(w.is_empty(), "nothing to warn about: {w:?}");
    }

    #[test]
    fn a_rate_off_by_more_than_one_percent_is_warned() {
        let (c, m, r) = (config(), machine(RtState::from_bits(1, 1)), rate(940.0));
        let w = warnings(&inputs_with(&c, &m, &r));
        assert!(w.iter().any(|x| x.contains("940.000 Hz")), "{w:?}");
    }

    #[test]
    fn the_rate_is_rounded_to_three_decimals() {
        assert_eq!(round3(999.99949), 999.999, "rounded down");
        assert_eq!(round3(999.9996), 1000.0, "rounded up");
    }
}
