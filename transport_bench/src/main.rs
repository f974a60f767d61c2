//! `transport-bench`: the sample → command exchange of servod over iceoryx2
//! and over a Unix domain socket, periodic at 1 kHz and as fast as possible,
//! between this process and a responder child (`transport-bench responder`,
//! started by itself). Reports both round-trip distributions (p50, p90, p99,
//! p99.9, max) and the ratio UDS / iceoryx2, as a table or `--json`.
//!
//! Exit codes: 0 done, 1 a run failed (set-up, lost peer), 2 bad arguments.

use anyhow::{anyhow, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use realtime::stats::format_us as us;
use serde::Serialize;
use std::io::Write;
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};
use transport_bench::futex::{self, FutexInitiator, FutexResponder};
use transport_bench::iox::{IoxInitiator, IoxResponder};
use transport_bench::uds::{UdsInitiator, UdsResponder};
use transport_bench::wire::{COMMAND_BYTES, SAMPLE_BYTES};
use transport_bench::{run_initiator, run_responder, Distribution, Initiator, Pace, Wait};

/// How long the responder gets to attach.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);
/// The responder exits after this long without a sample.
const RESPONDER_IDLE: Duration = Duration::from_secs(10);
/// Period of the periodic runs, ns (servod's default).
const PERIOD_NS: u64 = 1_000_000;

const EXAMPLES: &str = "\
Examples:
  transport-bench
  transport-bench --duration-s 10 --json > transport.json
  transport-bench --pace flood --spin
  transport-bench --transport uds --rt-priority 80";

/// servod's sample → command exchange over iceoryx2 and over a Unix socket, timed.
#[derive(Debug, Parser)]
#[command(name = "transport-bench", version, after_help = EXAMPLES)]
struct Args {
    #[command(subcommand)]
    role: Option<Role>,
    /// Measurement time of each run (transport × pace), s.
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    duration_s: f64,
    /// Which transports to run.
    #[arg(long, value_enum, default_value_t = Which::All)]
    transport: Which,
    /// Periodic at 1 kHz (absolute deadlines), back to back (flood), or both.
    #[arg(long, value_enum, default_value_t = PaceArg::Both)]
    pace: PaceArg,
    /// Poll without sleeping instead of blocking (burns a core per process).
    #[arg(long)]
    spin: bool,
    /// SCHED_FIFO priority of both processes (1..=99); refused → warning.
    #[arg(long, value_name = "N")]
    rt_priority: Option<i32>,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Subcommand)]
enum Role {
    /// (internal) The command side, started by the measuring process.
    #[command(hide = true)]
    Responder {
        #[arg(long, value_enum)]
        transport: Transport,
        /// iceoryx2 service prefix or socket path.
        #[arg(long)]
        endpoint: String,
        #[arg(long)]
        spin: bool,
        #[arg(long)]
        rt_priority: Option<i32>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
enum Transport {
    Iceoryx2,
    Uds,
    /// A shared-memory mailbox woken by a futex: the wake-up floor.
    Futex,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Which {
    Iceoryx2,
    Uds,
    Futex,
    /// iceoryx2 and UDS.
    Both,
    /// iceoryx2, UDS and futex.
    All,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PaceArg {
    Periodic,
    Flood,
    Both,
}

/// Sets SCHED_FIFO on the calling thread; a warning with the remedy when refused.
fn set_fifo(priority: i32) -> Option<String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is valid; 0 names the calling thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        None
    } else {
        Some(format!(
            "--rt-priority {priority} refused ({}): run with CAP_SYS_NICE or an rtprio limit",
            std::io::Error::last_os_error()
        ))
    }
}

fn wait_of(spin: bool) -> Wait {
    if spin {
        Wait::Spin
    } else {
        Wait::Block
    }
}

/// The responder process.
fn respond(
    transport: Transport,
    endpoint: &str,
    spin: bool,
    rt_priority: Option<i32>,
) -> Result<()> {
    if let Some(w) = rt_priority.and_then(set_fifo) {
        eprintln!("transport-bench responder: warning: {w}");
    }
    let wait = wait_of(spin);
    match transport {
        Transport::Iceoryx2 => {
            iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
            run_responder(&mut IoxResponder::new(endpoint, wait)?, RESPONDER_IDLE)?;
        }
        Transport::Uds => {
            let path = std::path::Path::new(endpoint);
            run_responder(
                &mut UdsResponder::connect(path, CONNECT_TIMEOUT, wait)?,
                RESPONDER_IDLE,
            )?;
        }
        Transport::Futex => {
            run_responder(
                &mut FutexResponder::attach(endpoint, CONNECT_TIMEOUT, wait)?,
                RESPONDER_IDLE,
            )?;
        }
    }
    Ok(())
}

/// The responder child, killed if still running when dropped.
struct Peer(Child);

impl Peer {
    fn start(transport: Transport, endpoint: &str, args: &Args) -> Result<Self> {
        let exe = std::env::current_exe().context("cannot locate transport-bench")?;
        let mut cmd = Command::new(exe);
        cmd.arg("responder")
            .arg("--transport")
            .arg(match transport {
                Transport::Iceoryx2 => "iceoryx2",
                Transport::Uds => "uds",
                Transport::Futex => "futex",
            })
            .arg("--endpoint")
            .arg(endpoint)
            .stdin(Stdio::null());
        if args.spin {
            cmd.arg("--spin");
        }
        if let Some(p) = args.rt_priority {
            cmd.arg("--rt-priority").arg(p.to_string());
        }
        // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        Ok(Self(cmd.spawn().context("cannot start the responder")?))
    }

    fn check_alive(&mut self) -> Result<()> {
        match self.0.try_wait()? {
            Some(status) => Err(anyhow!("the responder exited early ({status})")),
            None => Ok(()),
        }
    }

    /// Waits for the responder to exit after the stop sample.
    fn finish(mut self) -> Result<()> {
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Some(status) = self.0.try_wait()? {
                return if status.success() {
                    Ok(())
                } else {
                    Err(anyhow!("the responder failed ({status})"))
                };
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Err(anyhow!("the responder did not exit after the stop sample"))
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

/// One run's figures.
#[derive(Debug, Clone, Serialize)]
struct RunReport {
    transport: Transport,
    /// "periodic_1khz" or "flood".
    pace: &'static str,
    exchanges: u64,
    lost: u64,
    missed_deadlines: u64,
    /// Exchanges per second.
    rate_hz: f64,
    /// Send of the sample → receipt of the command, in the initiator.
    round_trip_ns: Distribution,
}

/// UDS / iceoryx2 and futex / iceoryx2 for one pace (> 1: iceoryx2 is faster).
#[derive(Debug, Clone, Serialize)]
struct RatioReport {
    pace: &'static str,
    uds_over_iceoryx2_p50: Option<f64>,
    uds_over_iceoryx2_p99: Option<f64>,
    uds_over_iceoryx2_max: Option<f64>,
    futex_over_iceoryx2_p50: Option<f64>,
    futex_over_iceoryx2_p99: Option<f64>,
    futex_over_iceoryx2_max: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
struct Report {
    schema: &'static str,
    cpu_model: String,
    cores: usize,
    kernel: String,
    wait: Wait,
    duration_s: f64,
    sample_bytes: usize,
    command_bytes: usize,
    runs: Vec<RunReport>,
    ratios: Vec<RatioReport>,
    warnings: Vec<String>,
}

fn pace_name(p: Pace) -> &'static str {
    match p {
        Pace::Periodic { .. } => "periodic_1khz",
        Pace::Flood => "flood",
    }
}

/// Starts the responder, waits until it attached to `i`'s endpoint (shared
/// memory: iceoryx2, futex), measures, stops it.
fn attach_and_run(
    i: &mut dyn Initiator,
    transport: Transport,
    endpoint: &str,
    args: &Args,
    pace: Pace,
) -> Result<transport_bench::Measured> {
    let mut peer = Peer::start(transport, endpoint, args)?;
    let start = Instant::now();
    while !i.peer_connected() {
        peer.check_alive()?;
        if start.elapsed() >= CONNECT_TIMEOUT {
            return Err(anyhow!("the {transport:?} responder did not attach"));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let m = run_initiator(i, pace, Duration::from_secs_f64(args.duration_s))?;
    peer.finish()?;
    Ok(m)
}

/// One run: start the responder, connect, measure, stop.
fn measure(transport: Transport, pace: Pace, k: usize, args: &Args) -> Result<RunReport> {
    let endpoint = match transport {
        Transport::Iceoryx2 => format!("tb-{}-{k}", std::process::id()),
        Transport::Uds => std::env::temp_dir()
            .join(format!("transport-bench-{}-{k}.sock", std::process::id()))
            .display()
            .to_string(),
        Transport::Futex => futex::region_path(&format!("{}-{k}", std::process::id()))?,
    };
    let wait = wait_of(args.spin);
    let duration = Duration::from_secs_f64(args.duration_s);
    let measured = match transport {
        Transport::Iceoryx2 => {
            let mut i = IoxInitiator::new(&endpoint, wait)?;
            attach_and_run(&mut i, transport, &endpoint, args, pace)?
        }
        Transport::Uds => {
            let path = std::path::PathBuf::from(&endpoint);
            let listener = UdsInitiator::bind(&path)?;
            let peer = Peer::start(transport, &endpoint, args)?;
            let mut i = UdsInitiator::accept(&listener, CONNECT_TIMEOUT, wait)?;
            let m = run_initiator(&mut i, pace, duration);
            let _ = std::fs::remove_file(&path);
            let m = m?;
            peer.finish()?;
            m
        }
        Transport::Futex => {
            let mut i = FutexInitiator::new(&endpoint, wait)?;
            attach_and_run(&mut i, transport, &endpoint, args, pace)?
        }
    };
    Ok(RunReport {
        transport,
        pace: pace_name(pace),
        exchanges: measured.exchanges,
        lost: measured.lost,
        missed_deadlines: measured.missed_deadlines,
        rate_hz: (measured.exchanges as f64 / measured.elapsed_s.max(1e-9) * 1000.0).round()
            / 1000.0,
        round_trip_ns: Distribution::of(&measured.round_trip),
    })
}

fn ratio(a: u64, b: u64) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

fn machine() -> (String, usize, String) {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    (cpu, cores, kernel)
}

fn run(args: &Args) -> Result<Report> {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let mut warnings = Vec::new();
    if let Some(w) = args.rt_priority.and_then(set_fifo) {
        warnings.push(w);
    }
    let transports: &[Transport] = match args.transport {
        Which::Iceoryx2 => &[Transport::Iceoryx2],
        Which::Uds => &[Transport::Uds],
        Which::Futex => &[Transport::Futex],
        Which::Both => &[Transport::Iceoryx2, Transport::Uds],
        Which::All => &[Transport::Iceoryx2, Transport::Uds, Transport::Futex],
    };
    let paces: &[Pace] = match args.pace {
        PaceArg::Periodic => &[Pace::Periodic {
            period_ns: PERIOD_NS,
        }],
        PaceArg::Flood => &[Pace::Flood],
        PaceArg::Both => &[
            Pace::Periodic {
                period_ns: PERIOD_NS,
            },
            Pace::Flood,
        ],
    };
    let mut runs = Vec::new();
    let mut k = 0;
    for &pace in paces {
        for &t in transports {
            k += 1;
            let r = measure(t, pace, k, args)
                .with_context(|| format!("{t:?} {} run", pace_name(pace)))?;
            if r.lost > 0 {
                warnings.push(format!(
                    "{t:?} {}: {} exchanges lost (no answer within 200 ms): the machine is overloaded",
                    r.pace, r.lost
                ));
            }
            runs.push(r);
        }
    }
    let ratios = paces
        .iter()
        .filter_map(|&p| {
            let name = pace_name(p);
            let of = |t| runs.iter().find(|r| r.transport == t && r.pace == name);
            let i = &of(Transport::Iceoryx2)?.round_trip_ns;
            let over = |t, f: fn(&Distribution) -> u64| {
                of(t).and_then(|r| ratio(f(&r.round_trip_ns), f(i)))
            };
            let (u, x) = (Transport::Uds, Transport::Futex);
            Some(RatioReport {
                pace: name,
                uds_over_iceoryx2_p50: over(u, |d| d.p50_ns),
                uds_over_iceoryx2_p99: over(u, |d| d.p99_ns),
                uds_over_iceoryx2_max: over(u, |d| d.max_ns),
                futex_over_iceoryx2_p50: over(x, |d| d.p50_ns),
                futex_over_iceoryx2_p99: over(x, |d| d.p99_ns),
                futex_over_iceoryx2_max: over(x, |d| d.max_ns),
            })
        })
        .collect();
    if args.rt_priority.is_none() {
        warnings.push(
            "no --rt-priority: both processes ran under SCHED_OTHER (use --rt-priority 80 with CAP_SYS_NICE)"
                .into(),
        );
    }
    let (cpu_model, cores, kernel) = machine();
    Ok(Report {
        schema: "transport-bench/1",
        cpu_model,
        cores,
        kernel,
        wait: wait_of(args.spin),
        duration_s: args.duration_s,
        sample_bytes: SAMPLE_BYTES,
        command_bytes: COMMAND_BYTES,
        runs,
        ratios,
        warnings,
    })
}

fn text(r: &Report) -> String {
    let mut out = format!(
        "transport-bench: {} B sample → {} B command, {:?} waits, {:.1} s per run\nmachine: {}, {} cores, kernel {}\n\n  {:<24}{:>9}{:>9}{:>9}{:>9}{:>9}{:>11}{:>6}\n",
        r.sample_bytes, r.command_bytes, r.wait, r.duration_s, r.cpu_model, r.cores, r.kernel,
        "round trip µs", "p50", "p90", "p99", "p99.9", "max", "rate Hz", "lost"
    );
    for run in &r.runs {
        let d = &run.round_trip_ns;
        out.push_str(&format!(
            "  {:<24}{:>9}{:>9}{:>9}{:>9}{:>9}{:>11.1}{:>6}\n",
            format!("{:?} {}", run.transport, run.pace).to_lowercase(),
            us(d.p50_ns),
            us(d.p90_ns),
            us(d.p99_ns),
            us(d.p99_9_ns),
            us(d.max_ns),
            run.rate_hz,
            run.lost
        ));
    }
    let f = |x: Option<f64>| x.map_or("n/a".into(), |x| format!("{x:.2}×"));
    for q in &r.ratios {
        out.push_str(&format!(
            "\nUDS / iceoryx2 ({}): p50 {}, p99 {}, max {}",
            q.pace,
            f(q.uds_over_iceoryx2_p50),
            f(q.uds_over_iceoryx2_p99),
            f(q.uds_over_iceoryx2_max)
        ));
        if q.futex_over_iceoryx2_p50.is_some() {
            out.push_str(&format!(
                "\nfutex / iceoryx2 ({}): p50 {}, p99 {}, max {}",
                q.pace,
                f(q.futex_over_iceoryx2_p50),
                f(q.futex_over_iceoryx2_p99),
                f(q.futex_over_iceoryx2_max)
            ));
        }
    }
    out.push('\n');
    for w in &r.warnings {
        out.push_str(&format!("warning: {w}\n"));
    }
    out
}

fn main() -> ExitCode {
    let args = Args::parse();
    if let Some(Role::Responder {
        transport,
        endpoint,
        spin,
        rt_priority,
    }) = &args.role
    {
        return match respond(*transport, endpoint, *spin, *rt_priority) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("transport-bench responder: {e:#}");
                ExitCode::from(1)
            }
        };
    }
    if !(args.duration_s.is_finite() && args.duration_s > 0.0 && args.duration_s <= 3600.0) {
        eprintln!(
            "transport-bench: --duration-s must be in (0, 3600], got {}",
            args.duration_s
        );
        return ExitCode::from(2);
    }
    if let Some(p) = args.rt_priority {
        if !(1..=99).contains(&p) {
            eprintln!("transport-bench: --rt-priority must be in 1..=99, got {p}");
            return ExitCode::from(2);
        }
    }
    match run(&args) {
        Ok(report) => {
            let mut out = std::io::stdout().lock();
            let written = if args.json {
                serde_json::to_writer_pretty(&mut out, &report)
                    .map_err(std::io::Error::from)
                    .and_then(|()| writeln!(out))
            } else {
                out.write_all(text(&report).as_bytes())
            };
            match written {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("transport-bench: {e}");
                    ExitCode::from(1)
                }
            }
        }
        Err(e) => {
            eprintln!("transport-bench: {e:#}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_definition_is_consistent() {
        Args::command().debug_assert();
    }
}
