//! `servod-bench`: how well the 1 kHz loop holds its period, measured on
//! the real processes (see `bench`). `servoctl bench ARGS` runs
//! `servod-bench --namespace NS [--json] ARGS`; it links the laws (the
//! control-step comparison) and the simulator's report types, which
//! servoctl does not.

mod bench;

use clap::Parser;
use client::exit::{finish, EXIT_OK};

/// Measure the real-time loop: end-to-end latency, tick times, jitter, rate, baselines.
#[derive(Debug, Parser)]
#[command(name = "servod-bench", version, about, args_override_self = true)]
struct Cli {
    /// Namespace of a rig to attach to (with --attach); a private one is used otherwise.
    #[arg(long, default_value = shm_types::services::DEFAULT_NAMESPACE)]
    namespace: String,
    /// Print one JSON document on stdout instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    bench: bench::BenchArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    client::exit::init_logging();
    client::interrupt::install_stop_handler();
    finish(
        bench::plan(&cli.bench)
            .and_then(|plan| bench::run(&plan, &cli.namespace, cli.json))
            .map(|()| EXIT_OK),
    )
}
