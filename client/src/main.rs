//! `servoctl`: the command-line client of servod.
//!
//! `main` is a pipeline: parse (clap) → validate (arguments into an `Action`,
//! nothing sent yet) → run (talk to the daemon / plant) → report (text or
//! JSON on stdout; errors as `error: …` on stderr).
//!
//! Exit codes: 0 ok (demo: converged), 1 no daemon / plant or I/O error,
//! 2 request refused (by servod, or invalid arguments), 3 demo not converged,
//! 130 interrupted.

mod bench;
mod children;
mod cli;
mod demo;
mod demo_franka;
mod experiment;
mod privilege;
mod remote;

use client::{output, rpc, telemetry};

use anyhow::Result;
use clap::{CommandFactory, Parser};
use cli::{Cli, Command, WatchArgs};
use output::{AckReport, DemoSummary, JointsReport, ParamRow, StatusReport, TelemetryRecord};
use rpc::{Refused, Session};
use serde::Serialize;
use shm_types::{ControlRequest, FixedText, RequestCode};
use std::io::{BufWriter, Write};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Exit code: success.
const EXIT_OK: u8 = 0;
/// Exit code: no daemon / plant, transport or I/O error.
const EXIT_ERROR: u8 = 1;
/// Exit code: the request was refused (by servod or by argument validation).
const EXIT_REFUSED: u8 = 2;
/// Exit code: the demo did not converge in time.
const EXIT_NOT_CONVERGED: u8 = 3;
/// Exit code: stopped by Ctrl-C / SIGTERM.
const EXIT_INTERRUPTED: u8 = 130;

/// Set by the Ctrl-C / SIGTERM handler; long-running commands poll it.
static STOP: AtomicBool = AtomicBool::new(false);

/// True once Ctrl-C or SIGTERM was received.
pub fn interrupted() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Fails with `Interrupted` once Ctrl-C or SIGTERM was received: the check
/// the waiting loops of `demo` and `bench` make between polls.
pub fn check_interrupt() -> Result<()> {
    if interrupted() {
        Err(Interrupted.into())
    } else {
        Ok(())
    }
}

/// The run was interrupted by Ctrl-C / SIGTERM.
#[derive(Debug)]
pub struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

/// Checks a name that travels in a `FixedText<N>`.
pub fn check_name(name: &str, capacity: usize, what: &str) -> Result<(), Refused> {
    if name.is_empty() {
        Err(Refused::local(format!("{what} must not be empty")))
    } else if name.len() > capacity {
        Err(Refused::local(format!(
            "{what} {} is {} bytes, longer than {capacity}",
            shorten(name),
            name.len()
        )))
    } else {
        Ok(())
    }
}

/// A scheme name servod knows (checked here, before anything is started).
pub fn check_scheme(name: &str, flag: &str) -> Result<(), Refused> {
    check_name(name, 48, flag)?;
    let registry = daemon::control::registry::Registry::new(daemon::controller::DIMS);
    if registry.index_of(name).is_none() {
        return Err(Refused::local(format!(
            "{flag} {}: unknown scheme; available: {}",
            shorten(name),
            registry.names_joined()
        )));
    }
    Ok(())
}

/// `s` quoted, cut to its first 40 characters: an error message never
/// echoes a 100 kB argument.
pub fn shorten(s: &str) -> String {
    match s.char_indices().nth(40) {
        Some((end, _)) => format!("{:?}…", &s[..end]),
        None => format!("{s:?}"),
    }
}

/// A path given on the command line: not empty, at most `PATH_MAX` bytes.
pub fn check_path(path: &std::path::Path, flag: &str) -> Result<(), Refused> {
    let len = path.as_os_str().len();
    if len == 0 {
        return Err(Refused::local(format!("{flag} must not be empty")));
    }
    if len >= libc::PATH_MAX as usize {
        return Err(Refused::local(format!(
            "{flag} is {len} bytes, longer than a path can be ({})",
            libc::PATH_MAX
        )));
    }
    Ok(())
}

/// Fastest `watch --rate`, Hz (the loop's own rate).
pub const MAX_WATCH_RATE_HZ: f64 = 1000.0;

/// Largest translation a target may have, m (the daemon's plausible scene).
pub const MAX_TARGET_M: f64 = 100.0;

/// A pose typed by a user (translation m, θu deg) → wire values (m, rad).
pub fn pose_from_user(t_m: &[f64], thetau_deg: &[f64], flag: &str) -> Result<[f64; 6], Refused> {
    if t_m.len() != 3 || thetau_deg.len() != 3 {
        return Err(Refused::local(format!(
            "{flag} needs 3 translation and 3 rotation values"
        )));
    }
    if !t_m.iter().chain(thetau_deg).all(|v| v.is_finite()) {
        return Err(Refused::local(format!(
            "{flag}: every value must be a finite number"
        )));
    }
    if t_m.iter().any(|v| v.abs() > MAX_TARGET_M) {
        return Err(Refused::local(format!(
            "{flag}: each translation must be within ±{MAX_TARGET_M} m, got {t_m:?}"
        )));
    }
    let angle = thetau_deg.iter().map(|v| v * v).sum::<f64>().sqrt();
    if angle > 180.0 {
        return Err(Refused::local(format!(
            "{flag}: |θu| must be at most 180°, got {angle}°"
        )));
    }
    let r = |d: f64| d.to_radians();
    Ok([
        t_m[0],
        t_m[1],
        t_m[2],
        r(thetau_deg[0]),
        r(thetau_deg[1]),
        r(thetau_deg[2]),
    ])
}

/// A validated command, ready to run.
enum Action {
    Status,
    /// One request whose answer is only acknowledged.
    Ack {
        request: ControlRequest,
        what: &'static str,
    },
    Params {
        scheme: String,
    },
    Watch {
        rate_hz: Option<f64>,
        count: Option<u64>,
    },
    Joints,
    Completions(clap_complete::Shell),
    Demo(demo::DemoPlan),
    Bench(bench::BenchPlan),
    Experiment(experiment::ExperimentPlan),
}

/// What a run produced, for `report`.
enum Outcome {
    Status(StatusReport),
    Ack(AckReport),
    Params(Vec<ParamRow>),
    Joints(JointsReport),
    Demo(DemoSummary),
    /// Already printed while running (watch, completions).
    Printed,
}

/// Arguments → `Action`, refusing what the daemon would refuse anyway.
fn validate(command: Command) -> Result<Action> {
    Ok(match command {
        Command::Status => Action::Status,
        Command::Switch { scheme } => {
            check_name(&scheme, 48, "scheme")?;
            let mut request = ControlRequest::new(RequestCode::Switch);
            request.name = FixedText::new(&scheme);
            Action::Ack {
                request,
                what: "switch",
            }
        }
        Command::Gain { lambda } => {
            if !lambda.is_finite() {
                return Err(Refused::local(format!(
                    "lambda must be a finite number, got {lambda}"
                ))
                .into());
            }
            let mut request = ControlRequest::new(RequestCode::SetGain);
            request.value = lambda;
            Action::Ack {
                request,
                what: "gain",
            }
        }
        Command::Target {
            translation,
            thetau_deg,
        } => {
            let mut request = ControlRequest::new(RequestCode::SetTarget);
            request.values = pose_from_user(&translation, &thetau_deg, "target")?;
            Action::Ack {
                request,
                what: "target",
            }
        }
        Command::Params { scheme } => {
            // No name: the current scheme; an empty one given is a mistake.
            if let Some(s) = &scheme {
                check_name(s, 48, "scheme")?;
            }
            let scheme = scheme.unwrap_or_default();
            Action::Params { scheme }
        }
        Command::Set { param, value } => {
            check_name(&param, 48, "parameter")?;
            if !param.contains('.') {
                return Err(Refused::local(format!(
                    "parameter {param:?} must be written scheme.param, e.g. classic.lambda"
                ))
                .into());
            }
            let mut request = ControlRequest::new(RequestCode::SetParam);
            request.name = FixedText::new(&param);
            match value.parse::<f64>() {
                Ok(v) if v.is_finite() => request.value = v,
                Ok(v) => {
                    return Err(Refused::local(format!("value must be finite, got {v}")).into())
                }
                Err(_) => {
                    check_name(&value, 32, "choice")?;
                    request.choice = FixedText::new(&value);
                }
            }
            Action::Ack {
                request,
                what: "set",
            }
        }
        Command::Watch(WatchArgs { rate, count }) => {
            if let Some(r) = rate {
                if !(r.is_finite() && r > 0.0 && r <= MAX_WATCH_RATE_HZ) {
                    return Err(Refused::local(format!(
                        "--rate must be in (0, {MAX_WATCH_RATE_HZ}] Hz, got {r}"
                    ))
                    .into());
                }
            }
            if count == Some(0) {
                return Err(Refused::local("--count must be at least 1").into());
            }
            Action::Watch {
                rate_hz: rate,
                count,
            }
        }
        Command::Joints => Action::Joints,
        Command::Completions { shell } => Action::Completions(shell),
        Command::Demo(args) => Action::Demo(demo::plan(&args)?),
        Command::Bench(args) => Action::Bench(bench::plan(&args)?),
        Command::Experiment(args) => Action::Experiment(experiment::plan(&args)?),
    })
}

/// Runs an action against the rig on `ns`.
fn run(action: Action, ns: &str, json: bool) -> Result<Outcome> {
    Ok(match action {
        Action::Status => {
            let session = Session::open(ns)?;
            Outcome::Status(StatusReport::new(ns, &session.control()?.status()?))
        }
        Action::Ack { request, what } => {
            let session = Session::open(ns)?;
            Outcome::Ack(AckReport::new(what, &session.control()?.request(request)?))
        }
        Action::Params { scheme } => {
            let session = Session::open(ns)?;
            let params = session.control()?.params(&scheme)?;
            Outcome::Params(params.iter().map(ParamRow::from).collect())
        }
        Action::Watch { rate_hz, count } => {
            install_stop_handler();
            // Text is decimated to 10 Hz unless told; JSON keeps every sample unless told.
            let rate = rate_hz.or(if json { None } else { Some(10.0) });
            watch(&Session::open(ns)?, rate, count, json)?;
            Outcome::Printed
        }
        Action::Joints => {
            let session = Session::open(ns)?;
            let mut reader = telemetry::open_joint_state(&session)?;
            let first = reader
                .wait_next(telemetry::FIRST_SAMPLE_TIMEOUT)?
                .ok_or_else(|| rpc::NotRunning::plant(ns))?;
            // The first sample may be an old history sample: take the newest.
            std::thread::sleep(std::time::Duration::from_millis(5));
            let j = reader.latest()?.unwrap_or(first);
            Outcome::Joints(JointsReport::from(&j))
        }
        Action::Completions(shell) => {
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "servoctl",
                &mut std::io::stdout(),
            );
            Outcome::Printed
        }
        Action::Demo(plan) => {
            install_stop_handler();
            Outcome::Demo(demo::run(&plan)?)
        }
        Action::Bench(plan) => {
            install_stop_handler();
            bench::run(&plan, ns, json)?;
            Outcome::Printed
        }
        Action::Experiment(plan) => {
            experiment::run(&plan, json)?;
            Outcome::Printed
        }
    })
}

/// Ctrl-C / SIGTERM set `STOP` instead of killing the process, so the demo
/// can stop its children and watch can flush its output.
fn install_stop_handler() {
    if let Err(e) = ctrlc::set_handler(|| STOP.store(true, Ordering::Relaxed)) {
        tracing::warn!("cannot install the Ctrl-C handler: {e}");
    }
}

/// `watch`: prints telemetry until `count` lines, Ctrl-C, or a stalled stream.
fn watch(session: &Session, rate_hz: Option<f64>, count: Option<u64>, json: bool) -> Result<()> {
    let mut reader = telemetry::open_telemetry(session)?;
    let first = telemetry::first_telemetry(&mut reader, &session.namespace)?;
    let mut decimator = telemetry::Decimator::new(rate_hz);
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut printed = 0u64;
    let mut pending = Some(first);
    let mut last_sample = Instant::now();
    let result = 'outer: loop {
        while let Some(t) = match pending.take() {
            Some(t) => Some(t),
            None => reader.next()?,
        } {
            last_sample = Instant::now();
            if !decimator.take(t.stamp_ns) {
                continue;
            }
            let written = if json {
                serde_json::to_writer(&mut out, &TelemetryRecord::from(&t))
                    .map_err(std::io::Error::from)
                    .and_then(|()| writeln!(out))
            } else {
                writeln!(out, "{}", output::watch_line(&t))
            };
            if let Err(e) = written {
                break 'outer Err(e);
            }
            printed += 1;
            if count.is_some_and(|n| printed >= n) {
                break 'outer Ok(());
            }
        }
        if let Err(e) = out.flush() {
            break Err(e);
        }
        if interrupted() {
            break Ok(());
        }
        if last_sample.elapsed() >= telemetry::STALL_TIMEOUT {
            let _ = out.flush();
            return Err(anyhow::anyhow!(
                "telemetry from servod on namespace {} stopped for {} s",
                session.namespace,
                telemetry::STALL_TIMEOUT.as_secs()
            ));
        }
        std::thread::sleep(telemetry::POLL);
    };
    let result = result.and_then(|()| out.flush());
    if reader.dropped > 0 {
        eprintln!(
            "warning: {} telemetry samples were dropped (the reader fell behind; try --rate)",
            reader.dropped
        );
    }
    match result {
        // A closed pipe (`servoctl watch | head`) ends the stream normally.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.map_err(Into::into),
    }
}

fn print_json<T: Serialize>(value: &T) -> Result<()> {
    let mut out = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut out, value)?;
    writeln!(out)?;
    Ok(())
}

/// Prints an outcome; returns the exit code.
fn report(outcome: Outcome, json: bool) -> Result<u8> {
    let print = |text: String| -> Result<()> {
        std::io::stdout().lock().write_all(text.as_bytes())?;
        Ok(())
    };
    match outcome {
        Outcome::Status(s) if json => print_json(&s)?,
        Outcome::Status(s) => print(output::status_text(&s))?,
        Outcome::Ack(a) if json => print_json(&a)?,
        Outcome::Ack(a) => print(a.text() + "\n")?,
        Outcome::Params(p) if json => print_json(&p)?,
        Outcome::Params(p) => print(output::params_table(&p))?,
        Outcome::Joints(j) if json => print_json(&j)?,
        Outcome::Joints(j) => print(j.text())?,
        Outcome::Demo(d) => {
            if json {
                print_json(&d)?;
            } else {
                print(d.text())?;
            }
            return Ok(if d.converged {
                EXIT_OK
            } else {
                EXIT_NOT_CONVERGED
            });
        }
        Outcome::Printed => {}
    }
    Ok(EXIT_OK)
}

/// The exit code of an error, by kind.
fn exit_code(error: &anyhow::Error) -> u8 {
    if error.is::<Refused>() {
        EXIT_REFUSED
    } else if error.is::<Interrupted>() {
        EXIT_INTERRUPTED
    } else {
        EXIT_ERROR
    }
}

fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    rpc::quiet_iceoryx2_logs();
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging();
    let json = cli.json;
    let result = validate(cli.command)
        .and_then(|action| match &cli.remote {
            Some(endpoint) => remote::run(
                action,
                &remote::Remote {
                    endpoint,
                    token_file: cli.token_file.as_deref(),
                    namespace: &cli.namespace,
                },
                json,
            ),
            None => run(action, &cli.namespace, json),
        })
        .and_then(|outcome| report(outcome, json));
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            match e.downcast_ref::<Refused>() {
                Some(r) => eprintln!("error: {r}"),
                None => eprintln!("error: {e:#}"),
            }
            ExitCode::from(exit_code(&e))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn action(args: &[&str]) -> Result<Action> {
        let cli = Cli::try_parse_from(std::iter::once("servoctl").chain(args.iter().copied()))
            .expect("arguments parse");
        validate(cli.command)
    }

    #[test]
    fn target_degrees_are_sent_as_radians() {
        let Ok(Action::Ack { request, .. }) = action(&[
            "target",
            "--translation",
            "0.1",
            "0",
            "0.5",
            "--thetau-deg",
            "0",
            "90",
            "0",
        ]) else {
            panic!("target must validate");
        };
        assert_eq!(
            request.code,
            RequestCode::SetTarget.code(),
            "SetTarget code"
        );
        assert_eq!(request.values[0], 0.1, "translation in m unchanged");
        assert!(
            (request.values[4] - std::f64::consts::FRAC_PI_2).abs() < 1e-15,
            "90 deg → π/2 rad, got {}",
            request.values[4]
        );
    }

    #[test]
    fn set_sends_numbers_as_value_and_words_as_choice() {
        let Ok(Action::Ack { request, .. }) = action(&["set", "gpm.rho", "0.25"]) else {
            panic!("number must validate");
        };
        assert_eq!(request.value, 0.25, "number in value");
        assert_eq!(request.choice.as_str(), Some(""), "no choice for a number");
        assert_eq!(
            request.name.as_str(),
            Some("gpm.rho"),
            "scheme.param in name"
        );
        let Ok(Action::Ack { request, .. }) = action(&["set", "classic.interaction", "mean"])
        else {
            panic!("choice must validate");
        };
        assert_eq!(request.choice.as_str(), Some("mean"), "word in choice");
    }

    #[test]
    fn invalid_arguments_are_refused_before_sending() {
        assert!(action(&["gain", "nan"]).is_err(), "NaN gain");
        assert!(
            action(&["set", "lambda", "0.5"]).is_err(),
            "param without scheme"
        );
        assert!(
            action(&["set", "gpm.rho", "inf"]).is_err(),
            "infinite value"
        );
        assert!(action(&["watch", "--count", "0"]).is_err(), "zero count");
        assert!(action(&["watch", "--rate", "-1"]).is_err(), "negative rate");
        let long = "x".repeat(49);
        assert!(
            action(&["switch", &long]).is_err(),
            "name beyond FixedText<48>"
        );
    }

    #[test]
    fn refusals_map_to_exit_code_two_and_others_to_one() {
        assert_eq!(
            exit_code(&Refused::local("bad").into()),
            EXIT_REFUSED,
            "refused → 2"
        );
        assert_eq!(
            exit_code(&anyhow::anyhow!("no daemon")),
            EXIT_ERROR,
            "other → 1"
        );
        assert_eq!(
            exit_code(&Interrupted.into()),
            EXIT_INTERRUPTED,
            "Ctrl-C → 130"
        );
        let wrapped = anyhow::Error::from(Refused::local("bad")).context("while switching");
        assert_eq!(exit_code(&wrapped), EXIT_REFUSED, "context keeps the kind");
    }
}
