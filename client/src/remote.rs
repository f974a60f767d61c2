//! `servoctl --remote ENDPOINT`: the same commands against a `servod-bridge`
//! on another machine, over Zenoh — without linking Zenoh into servoctl.
//!
//! servoctl runs the transport helper `servod-bridge remote --connect
//! ENDPOINT --namespace NS [--token-file F] control|watch` (found beside
//! servoctl, else on `PATH`; override with `$SERVOCTL_BRIDGE`) and talks to it
//! in JSON lines (`client::wire::HelperLine`), the way git talks to its
//! remote helpers. Arguments are validated here first, and the answers are
//! rendered by the same `report` and `watch` printing as local commands, so
//! the output, the JSON and the exit codes are those of a local servoctl.
//! A request the bridge refuses (read-only, wrong token) comes back as a
//! `refused` response: exit code 2 with the bridge's message.

use crate::action::{Action, Outcome};
use anyhow::{anyhow, Context, Result};
use client::output::{self, AckReport, ParamRow, StatusReport, TelemetryRecord};
use client::rpc::{self, Refused};
use client::telemetry::{self, Decimator};
use client::wire::{HelperLine, RequestJson};
use shm_types::{ControlRequest, ControlResponse, ParamInfo, RequestCode, Telemetry};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// Name of the helper binary (crate `bridge`).
const HELPER: &str = "servod-bridge";

/// Environment variable naming the helper binary explicitly.
const HELPER_ENV: &str = "SERVOCTL_BRIDGE";

/// How long one answer may take: connection and bridge check (the helper's
/// 5 s each), then servod's answer.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(15);

/// Where `servoctl --remote` sends its commands.
#[derive(Debug, Clone)]
pub struct Remote<'a> {
    pub endpoint: &'a str,
    pub token_file: Option<&'a Path>,
    pub namespace: &'a str,
}

/// Runs `action` through the bridge at `remote.endpoint`.
pub fn run(action: Action, remote: &Remote, json: bool) -> Result<Outcome> {
    let ns = remote.namespace;
    Ok(match action {
        Action::Status => {
            let status = Helper::control(remote)?
                .request(ControlRequest::new(RequestCode::Status))?
                .status;
            Outcome::Status(StatusReport::new(ns, &status))
        }
        Action::Ack { request, what } => Outcome::Ack(AckReport::new(
            what,
            &Helper::control(remote)?.request(request)?,
        )),
        Action::Params { scheme } => {
            let params = Helper::control(remote)?.params(&scheme)?;
            Outcome::Params(params.iter().map(ParamRow::from).collect())
        }
        Action::Watch { rate_hz, count } => {
            client::interrupt::install_stop_handler();
            let rate = rate_hz.or(if json { None } else { Some(10.0) });
            watch(Helper::spawn(remote, "watch")?, remote, rate, count, json)?;
            Outcome::Printed
        }
        // Needs no daemon: same as local.
        Action::Completions(shell) => crate::local::run(Action::Completions(shell), ns, json)?,
        Action::Joints => {
            return Err(Refused::local(
                "`joints` is not available with --remote: the bridge forwards servod's control \
                 and telemetry, not the plant's joint stream (see `watch --json`, field q_rad)",
            )
            .into())
        }
        _ => {
            return Err(Refused::local(
                "this command runs processes on this machine and is not available with --remote; \
                 with --remote use status, watch, switch, gain, target, params or set",
            )
            .into())
        }
    })
}

/// Unique request ids: process id in the high half, a counter in the low half.
fn next_id() -> u64 {
    static COUNTER: AtomicU64 = AtomicU64::new(1);
    (u64::from(std::process::id()) << 32) | (COUNTER.fetch_add(1, Ordering::Relaxed) & 0xffff_ffff)
}

/// The helper binary: `$SERVOCTL_BRIDGE`, beside servoctl, else on `PATH`.
fn helper_path() -> PathBuf {
    if let Some(p) = std::env::var_os(HELPER_ENV) {
        return PathBuf::from(p);
    }
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join(HELPER)))
        .filter(|p| p.exists())
        .unwrap_or_else(|| PathBuf::from(HELPER))
}

/// A running `servod-bridge remote` and the lines it writes.
struct Helper {
    endpoint: String,
    child: Child,
    stdin: Option<ChildStdin>,
    lines: Receiver<std::io::Result<String>>,
}

impl Helper {
    fn spawn(remote: &Remote, mode: &str) -> Result<Self> {
        let path = helper_path();
        let mut command = Command::new(&path);
        command.arg("remote").args([
            "--connect",
            remote.endpoint,
            "--namespace",
            remote.namespace,
        ]);
        if let Some(f) = remote.token_file {
            command.arg("--token-file").arg(f);
        }
        let mut child = command
            .arg(mode)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| {
                format!(
                    "--remote needs {HELPER} (crate `bridge`) beside servoctl or on PATH; cannot run {}",
                    path.display()
                )
            })?;
        let stdout = child
            .stdout
            .take()
            .ok_or_else(|| anyhow!("{HELPER} has no stdout"))?;
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Ok(Self {
            endpoint: remote.endpoint.to_string(),
            stdin: child.stdin.take(),
            child,
            lines,
        })
    }

    fn control(remote: &Remote) -> Result<Self> {
        Self::spawn(remote, "control")
    }

    /// The next line, `None` on timeout.
    fn next_line(&mut self, timeout: Duration) -> Result<Option<HelperLine>> {
        match self.lines.recv_timeout(timeout) {
            Ok(line) => {
                let line = line.context("cannot read from servod-bridge remote")?;
                let parsed = serde_json::from_str(&line).with_context(|| {
                    format!("servod-bridge remote wrote something unreadable: {line}")
                })?;
                Ok(Some(parsed))
            }
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                let status = self.child.wait().ok();
                Err(anyhow!(
                    "servod-bridge remote stopped without answering ({})",
                    status.map_or("unknown status".to_string(), |s| s.to_string())
                ))
            }
        }
    }

    /// Sends `request` (fresh id) and returns servod's response whatever its code.
    fn call(&mut self, mut request: ControlRequest) -> Result<ControlResponse> {
        request.id = next_id();
        let json = RequestJson::from_request(&request).map_err(|e| Refused::local(e.0))?;
        let stdin = self
            .stdin
            .as_mut()
            .ok_or_else(|| anyhow!("servod-bridge remote's input is closed"))?;
        serde_json::to_writer(&mut *stdin, &json)?;
        stdin.write_all(b"\n")?;
        stdin.flush()?;
        loop {
            match self.next_line(ANSWER_TIMEOUT)? {
                Some(HelperLine::Response(r)) => {
                    let response = r.to_response().map_err(|e| anyhow!("{e}"))?;
                    if response.id == request.id {
                        return Ok(response);
                    }
                }
                Some(HelperLine::Error(e)) => return Err(e.into()),
                Some(HelperLine::Telemetry(_)) => {}
                None => {
                    return Err(anyhow!(
                        "no answer from servod-bridge at {} within {} s",
                        self.endpoint,
                        ANSWER_TIMEOUT.as_secs()
                    ))
                }
            }
        }
    }

    /// Sends `request`; any code but `Ok` becomes `Refused` (exit code 2).
    fn request(&mut self, request: ControlRequest) -> Result<ControlResponse> {
        let response = self.call(request)?;
        rpc::check(&response)?;
        Ok(response)
    }

    /// Every parameter of `scheme` (empty: the current scheme).
    fn params(&mut self, scheme: &str) -> Result<Vec<ParamInfo>> {
        rpc::read_params(scheme, |request| self.request(request))
    }
}

impl Drop for Helper {
    fn drop(&mut self) {
        // EOF on its stdin ends the helper; make sure it is gone.
        self.stdin.take();
        let deadline = Instant::now() + Duration::from_millis(500);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The next telemetry sample, `None` on timeout.
fn next_sample(helper: &mut Helper, timeout: Duration) -> Result<Option<Telemetry>> {
    match helper.next_line(timeout)? {
        Some(HelperLine::Telemetry(v)) => {
            let json: TelemetryRecord = serde_json::from_value(v)
                .context("servod-bridge sent telemetry that is not a watch --json record")?;
            Ok(Some(json.to_telemetry().map_err(|e| anyhow!("{e}"))?))
        }
        Some(HelperLine::Error(e)) => Err(e.into()),
        Some(HelperLine::Response(_)) | None => Ok(None),
    }
}

/// `watch` over the bridge: the same lines as a local watch.
fn watch(
    mut helper: Helper,
    remote: &Remote,
    rate_hz: Option<f64>,
    count: Option<u64>,
    json: bool,
) -> Result<()> {
    let first_deadline = Instant::now() + ANSWER_TIMEOUT;
    let first = loop {
        if let Some(t) = next_sample(&mut helper, telemetry::POLL * 100)? {
            break t;
        }
        if client::interrupt::interrupted() {
            return Ok(());
        }
        if Instant::now() >= first_deadline {
            return Err(anyhow!(
                "no telemetry from servod-bridge for namespace {} at {} within {} s (is servod running there?)",
                remote.namespace,
                remote.endpoint,
                ANSWER_TIMEOUT.as_secs()
            ));
        }
    };
    let mut decimator = Decimator::new(rate_hz);
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut printed = 0u64;
    let mut pending = Some(first);
    let mut last_sample = Instant::now();
    let result = loop {
        let t = match pending.take() {
            Some(t) => Some(t),
            None => next_sample(&mut helper, Duration::from_millis(50))?,
        };
        if let Some(t) = t {
            last_sample = Instant::now();
            if decimator.take(t.stamp_ns) {
                let written = if json {
                    serde_json::to_writer(&mut out, &TelemetryRecord::from(&t))
                        .map_err(std::io::Error::from)
                        .and_then(|()| writeln!(out))
                } else {
                    writeln!(out, "{}", output::watch_line(&t))
                };
                if let Err(e) = written.and_then(|()| out.flush()) {
                    break Err(e);
                }
                printed += 1;
                if count.is_some_and(|n| printed >= n) {
                    break Ok(());
                }
            }
        }
        if client::interrupt::interrupted() {
            break Ok(());
        }
        if last_sample.elapsed() >= telemetry::STALL_TIMEOUT {
            let _ = out.flush();
            return Err(anyhow!(
                "telemetry from servod-bridge for namespace {} stopped for {} s",
                remote.namespace,
                telemetry::STALL_TIMEOUT.as_secs()
            ));
        }
    };
    match result.and_then(|()| out.flush()) {
        // A closed pipe (`servoctl watch | head`) ends the stream normally.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.map_err(Into::into),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::cli::Cli;
    use clap::Parser;

    #[test]
    fn remote_and_token_file_are_global_and_the_token_needs_remote() {
        let cli = Cli::try_parse_from([
            "servoctl",
            "switch",
            "gpm",
            "--remote",
            "tcp/127.0.0.1:7447",
            "--token-file",
            "t",
        ])
        .expect("global flags after the subcommand");
        assert_eq!(
            cli.remote.as_deref(),
            Some("tcp/127.0.0.1:7447"),
            "endpoint"
        );
        assert!(cli.token_file.is_some(), "token file");
        assert!(
            Cli::try_parse_from(["servoctl", "--token-file", "t", "status"]).is_err(),
            "--token-file without --remote is refused"
        );
    }

    #[test]
    fn remote_request_ids_are_unique() {
        assert_ne!(next_id(), next_id(), "two requests must not share an id");
    }

    #[test]
    fn the_helper_can_be_named_by_the_environment() {
        // Only this test sets the variable.
        std::env::set_var(HELPER_ENV, "/opt/servod/bin/servod-bridge");
        assert_eq!(
            helper_path(),
            PathBuf::from("/opt/servod/bin/servod-bridge"),
            "$SERVOCTL_BRIDGE wins"
        );
        std::env::remove_var(HELPER_ENV);
    }
}
