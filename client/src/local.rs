//! Runs an `Action` against the local namespace (iceoryx2), and `watch`.

use crate::action::{Action, Outcome};
use crate::cli::Cli;
use crate::{demo, forward};
use anyhow::Result;
use clap::CommandFactory;
use client::interrupt::interrupted;
use client::output::{
    self, AckReport, JointsReport, ParamRow, PlantReport, StatusReport, TelemetryRecord,
};
use client::rpc::{self, Refused, Session};
use client::telemetry;
use std::io::{BufWriter, Write};
use std::time::Instant;

pub fn run(action: Action, ns: &str, json: bool) -> Result<Outcome> {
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
            client::interrupt::install_stop_handler();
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
        Action::Plant(action) => {
            let session = Session::open(ns)?;
            let response = rpc::plant_request(&session, action.code())?;
            let report = PlantReport::new(action.code(), &response);
            if report.code != "ok" {
                return Err(Refused {
                    code: shm_types::ResponseCode::try_from(response.code).ok(),
                    message: format!("the plant refused {:?}: {}", action.code(), report.message),
                }
                .into());
            }
            Outcome::Plant(report)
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
            client::interrupt::install_stop_handler();
            Outcome::Demo(demo::run(&plan)?)
        }
        Action::Forward(plan) => {
            forward::run(&plan, ns, json)?;
            Outcome::Printed
        }
    })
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
