//! `servod-bridge`: parse → validate → run the bridge (or the `remote`
//! helper of `servoctl --remote`) → report. Errors are printed as
//! `error: …` on stderr.
//!
//! Exit codes: 0 stopped by Ctrl-C / SIGTERM (remote: done), 1 start-up or
//! transport error.

use anyhow::{anyhow, Result};
use bridge::access::{read_token, Access};
use bridge::cli::{BridgeArgs, Cli, Command};
use bridge::serve::{self, BridgeConfig};
use bridge::zconfig::{self, Role};
use clap::Parser;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn init_logging(default: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    session::rpc::quiet_iceoryx2_logs();
}

/// Arguments → the bridge's configuration, refusing bad values up front
/// (servod's file and robot included: a bad URDF ends the bridge here).
fn validate(args: &BridgeArgs) -> Result<BridgeConfig> {
    let servod = bridge::arm::servod_settings(
        args.config.as_deref(),
        args.robot.as_deref(),
        args.base.as_deref(),
        args.tip.as_deref(),
    )?;
    let namespace = args.namespace.clone().unwrap_or(servod.namespace);
    shm_types::ServiceNames::new(&namespace)?;
    if !(args.rate.is_finite() && args.rate > 0.0) {
        return Err(anyhow!(
            "--rate must be a positive number of samples per second, got {}",
            args.rate
        ));
    }
    if !(args.image_rate.is_finite() && (0.0..=1000.0).contains(&args.image_rate)) {
        return Err(anyhow!(
            "--image-rate must be in [0, 1000] frames per second, got {}",
            args.image_rate
        ));
    }
    if let Some(addr) = &args.foxglove {
        bridge::live::parse_addr(addr)?;
    }
    let token = args.token_file.as_deref().map(read_token).transpose()?;
    if let Some(arm) = servod.view.robots.configured() {
        tracing::info!("3D view: {}", arm.label);
    }
    Ok(BridgeConfig {
        namespace,
        rate_hz: args.rate,
        access: Access {
            allow_control: args.allow_control,
            token,
        },
        foxglove: args.foxglove.clone(),
        view: Arc::new(servod.view),
        image_rate_hz: args.image_rate,
    })
}

fn run_bridge(args: &BridgeArgs) -> Result<()> {
    let config = validate(args)?;
    let zenoh_config = zconfig::build(&args.zenoh, Role::Bridge)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .map_err(|e| anyhow!("cannot install the Ctrl-C handler: {e}"))?;
    }
    let c = serve::run(&config, zenoh_config, stop)?;
    tracing::info!(
        "stopped: {} telemetry samples read, {} missed, {} published, {} dropped at hand-off; {} control requests ({} refused)",
        c.received,
        c.missed,
        c.published,
        c.handoff_dropped,
        c.control_requests,
        c.control_refused
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Remote(args)) => {
            // The helper's stderr is servoctl's: only real problems go there.
            init_logging("error");
            ExitCode::from(bridge::remote::run(&args))
        }
        None => {
            init_logging("info,zenoh=warn");
            match run_bridge(&cli.bridge) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::from(1)
                }
            }
        }
    }
}
