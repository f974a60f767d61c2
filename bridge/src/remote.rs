//! `servod-bridge remote`: the transport helper of `servoctl --remote`.
//!
//! Like git's remote helpers (`git-remote-https` for `git fetch`), it owns
//! the network and nothing else: `servoctl` validates the arguments, runs
//! this helper, and renders its answers with its own code, so a remote
//! `servoctl` prints exactly what a local one prints and exits with the
//! same codes, while `servoctl` itself never links Zenoh.
//!
//! The protocol is JSON lines (`servod_schemas::wire::HelperLine`):
//! - `control`: one `RequestJson` per stdin line → one `{"response": ...}`
//!   or `{"error": ...}` line per request, in order;
//! - `watch`: one `{"telemetry": record}` line per sample of
//!   `servod/<ns>/telemetry`, until stdin or stdout closes.
//!
//! Before either, the helper opens a Zenoh session to `--connect` (failing
//! within `--timeout-s`) and checks that a bridge serves the namespace, so
//! "no bridge there" is one clear error line instead of a silent wait.

use crate::access::read_token;
use crate::cli::{RemoteArgs, RemoteMode};
use crate::keys::Keys;
use crate::zconfig::{self, Role};
use anyhow::{anyhow, Result};
use servod_schemas::wire::{HelperLine, RemoteError, RequestJson, ResponseJson};
use std::io::{BufRead, Write};
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::Wait;

/// Poll period while waiting for the bridge's queryables to be known.
const MATCH_POLL: Duration = Duration::from_millis(20);

fn write_line(out: &mut impl Write, line: &HelperLine) -> std::io::Result<()> {
    serde_json::to_writer(&mut *out, line)?;
    out.write_all(b"\n")?;
    out.flush()
}

fn error_line(message: String) -> HelperLine {
    HelperLine::Error(RemoteError { message })
}

/// Runs the helper; returns the process exit code (0 done, 1 error).
pub fn run(args: &RemoteArgs) -> u8 {
    let mut out = std::io::stdout().lock();
    match serve(args, &mut out) {
        Ok(()) => 0,
        Err(e) => {
            let _ = write_line(&mut out, &error_line(format!("{e:#}")));
            1
        }
    }
}

fn endpoints(args: &RemoteArgs) -> String {
    if args.zenoh.connect.is_empty() {
        "the endpoints of --zenoh-config".to_string()
    } else {
        args.zenoh.connect.join(", ")
    }
}

fn serve(args: &RemoteArgs, out: &mut impl Write) -> Result<()> {
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        return Err(anyhow!(
            "--timeout-s must be a positive number of seconds, got {}",
            args.timeout_s
        ));
    }
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let keys = Keys::new(&args.namespace)?;
    let token = args.token_file.as_deref().map(read_token).transpose()?;
    let config = zconfig::build(&args.zenoh, Role::Remote { timeout })?;
    let session = zenoh::open(config).wait().map_err(|e| {
        anyhow!(
            "cannot reach servod-bridge at {}: {e} (is it running there, and does it listen on that endpoint?)",
            endpoints(args)
        )
    })?;
    let wait_for_bridge = |key: &str| -> Result<zenoh::query::Querier<'static>> {
        let querier = session
            .declare_querier(key.to_string())
            .timeout(timeout)
            .wait()
            .map_err(|e| anyhow!("cannot declare a querier on {key}: {e}"))?;
        let start = Instant::now();
        loop {
            let matching = querier
                .matching_status()
                .wait()
                .map(|m| m.matching())
                .unwrap_or(false);
            if matching {
                return Ok(querier);
            }
            if start.elapsed() >= timeout {
                return Err(anyhow!(
                    "no servod-bridge serves namespace {} at {} (nothing answers {key}; start `servod-bridge --namespace {}` there)",
                    args.namespace,
                    endpoints(args),
                    args.namespace
                ));
            }
            std::thread::sleep(MATCH_POLL);
        }
    };
    match args.job {
        RemoteMode::Control => {
            let querier = wait_for_bridge(&keys.control)?;
            control(&querier, token.as_deref(), timeout, out)
        }
        RemoteMode::Watch => {
            let _status = wait_for_bridge(&keys.status)?;
            watch(&session, &keys, out)
        }
    }
}

/// One request line → one answer line, until stdin closes.
fn control(
    querier: &zenoh::query::Querier<'static>,
    token: Option<&str>,
    timeout: Duration,
    out: &mut impl Write,
) -> Result<()> {
    for line in std::io::stdin().lock().lines() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let answer = match serde_json::from_str::<RequestJson>(&line) {
            Err(e) => error_line(format!("servod-bridge remote: not a request line: {e}")),
            Ok(mut request) => {
                if let Some(t) = token {
                    request.token = t.to_string();
                }
                ask(querier, &request, timeout)
            }
        };
        write_line(out, &answer)?;
    }
    Ok(())
}

/// Sends one request and waits for the first answer.
fn ask(
    querier: &zenoh::query::Querier<'static>,
    request: &RequestJson,
    timeout: Duration,
) -> HelperLine {
    let body = match serde_json::to_vec(request) {
        Ok(b) => b,
        Err(e) => return error_line(format!("cannot encode the request: {e}")),
    };
    let replies = match querier
        .get()
        .payload(body)
        .encoding(Encoding::APPLICATION_JSON)
        .wait()
    {
        Ok(r) => r,
        Err(e) => return error_line(format!("cannot send the request: {e}")),
    };
    // The querier's timeout ends the reply stream; this bound is a backstop.
    let deadline = timeout + Duration::from_secs(1);
    match replies.recv_timeout(deadline) {
        Ok(Some(reply)) => match reply.result() {
            Ok(sample) => {
                let bytes = sample.payload().to_bytes();
                match serde_json::from_slice::<ResponseJson>(&bytes) {
                    Ok(r) => HelperLine::Response(Box::new(r)),
                    Err(e) => {
                        error_line(format!("servod-bridge answered something unreadable: {e}"))
                    }
                }
            }
            Err(reply_error) => {
                let bytes = reply_error.payload().to_bytes();
                let message = serde_json::from_slice::<RemoteError>(&bytes)
                    .map(|e| e.message)
                    .unwrap_or_else(|_| String::from_utf8_lossy(&bytes).into_owned());
                error_line(message)
            }
        },
        Ok(None) | Err(_) => error_line(format!(
            "servod-bridge did not answer within {:.1} s",
            timeout.as_secs_f64()
        )),
    }
}

/// Telemetry lines until stdout or stdin closes.
fn watch(session: &zenoh::Session, keys: &Keys, out: &mut impl Write) -> Result<()> {
    let subscriber = session
        .declare_subscriber(keys.telemetry.clone())
        .wait()
        .map_err(|e| anyhow!("cannot subscribe to {}: {e}", keys.telemetry))?;
    // servoctl holds our stdin open while it reads; EOF means it is gone.
    let (eof_tx, eof_rx) = std::sync::mpsc::channel::<()>();
    std::thread::spawn(move || {
        let mut sink = Vec::new();
        let _ = std::io::Read::read_to_end(&mut std::io::stdin().lock(), &mut sink);
        let _ = eof_tx.send(());
    });
    loop {
        if eof_rx.try_recv().is_ok() {
            return Ok(());
        }
        let sample = match subscriber.recv_timeout(Duration::from_millis(200)) {
            Ok(Some(s)) => s,
            Ok(None) => continue,
            Err(e) => return Err(anyhow!("telemetry subscription ended: {e}")),
        };
        let bytes = sample.payload().to_bytes();
        let written = out
            .write_all(b"{\"telemetry\":")
            .and_then(|()| out.write_all(&bytes))
            .and_then(|()| out.write_all(b"}\n"))
            .and_then(|()| out.flush());
        if written.is_err() {
            // servoctl closed the pipe: the watch is over.
            return Ok(());
        }
    }
}
