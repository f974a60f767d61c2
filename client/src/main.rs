//! `servoctl`: the command-line client of servod.
//!
//! `main` is a pipeline: parse (clap) → validate (arguments into an `Action`,
//! nothing sent yet) → run (talk to the daemon / plant) → report (text or
//! JSON on stdout; errors as `error: …` on stderr).
//!
//! Exit codes: 0 ok (demo: converged), 1 no daemon / plant or I/O error,
//! 2 request refused (by servod, or invalid arguments), 3 demo not converged,
//! 130 interrupted.

mod action;
mod cli;
mod demo;
mod demo_camera;
mod demo_franka;
mod demo_plan;
mod demo_servo;
mod forward;
mod local;
mod remote;

// The rig helpers (args, binaries, children, interrupt, privilege) live in
// the library: `servod-bench` shares them.
use client::args;

use action::{Action, Outcome};
use anyhow::Result;
use args::*;
use clap::Parser;
use cli::{Cli, Command, WatchArgs};
use client::exit::{finish, init_logging, EXIT_NOT_CONVERGED, EXIT_OK};
use client::output;
use client::rpc::Refused;
use serde::Serialize;
use shm_types::{ControlRequest, FixedText, RequestCode};
use std::io::Write;
use std::process::ExitCode;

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
        Command::Plant { action } => Action::Plant(action),
        Command::Completions { shell } => Action::Completions(shell),
        Command::Demo(args) => Action::Demo(demo::plan(&args)?),
        Command::Bench(args) => Action::Forward(forward::plan(forward::BENCH, args)?),
        Command::Experiment(args) => Action::Forward(forward::plan(forward::EXPERIMENT, args)?),
    })
}

/// Runs an action against the rig on `ns`.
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
        Outcome::Plant(p) if json => print_json(&p)?,
        Outcome::Plant(p) => print(p.text())?,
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
            None => local::run(action, &cli.namespace, json),
        })
        .and_then(|outcome| report(outcome, json));
    finish(result)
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
}
