//! `servod-experiment`: the papers' experiments in lockstep (see `cli`).
//! `servoctl experiment ARGS` runs `servod-experiment --namespace NS
//! [--json] ARGS`: the laws and the simulator are linked here, not in
//! servoctl.

mod cli;

use clap::Parser;
use client::exit::{finish, EXIT_OK};

/// Run one of the papers' experiments in lockstep; write CSV, PNG figures and report.md.
#[derive(Debug, Parser)]
#[command(name = "servod-experiment", version, about, args_override_self = true)]
struct Cli {
    /// Accepted for servoctl's sake: an experiment runs in-process, on no namespace.
    #[arg(long, hide = true, default_value = "")]
    namespace: String,
    /// Print one JSON document on stdout instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    experiment: cli::ExperimentArgs,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    finish(
        cli::plan(&cli.experiment)
            .and_then(|plan| cli::run(&plan, cli.json))
            .map(|()| EXIT_OK),
    )
}
