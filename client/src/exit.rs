//! What `servoctl`, `servod-bench` and `servod-experiment` share at start
//! and exit: logging to stderr, the exit codes, and how an error is
//! printed (`error: …` on stderr, the code by its kind).

use crate::interrupt::Interrupted;
use crate::rpc::Refused;
use std::process::ExitCode;

/// Success.
pub const EXIT_OK: u8 = 0;
/// No daemon / plant, transport or I/O error.
pub const EXIT_ERROR: u8 = 1;
/// The request was refused (by servod or by argument validation).
pub const EXIT_REFUSED: u8 = 2;
/// The demo did not converge in time.
pub const EXIT_NOT_CONVERGED: u8 = 3;
/// Stopped by Ctrl-C / SIGTERM.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Logs to stderr (`RUST_LOG`, default `warn`), iceoryx2's own logs quiet.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    crate::rpc::quiet_iceoryx2_logs();
}

/// The exit code of an error, by kind.
pub fn exit_code(error: &anyhow::Error) -> u8 {
    if error.is::<Refused>() {
        EXIT_REFUSED
    } else if error.is::<Interrupted>() {
        EXIT_INTERRUPTED
    } else {
        EXIT_ERROR
    }
}

/// The process's exit: the code on success, else the error printed.
pub fn finish(result: anyhow::Result<u8>) -> ExitCode {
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
    use anyhow::Context;

    #[test]
    fn refusals_map_to_exit_code_two_and_others_to_one() {
        assert_eq!(exit_code(&Refused::local("bad").into()), EXIT_REFUSED);
        assert_eq!(exit_code(&anyhow::anyhow!("no daemon")), EXIT_ERROR);
        assert_eq!(exit_code(&Interrupted.into()), EXIT_INTERRUPTED);
        let wrapped = Err::<(), _>(anyhow::Error::from(Refused::local("bad")))
            .context("while planning")
            .unwrap_err();
        assert_eq!(exit_code(&wrapped), EXIT_REFUSED, "context keeps the kind");
    }
}
