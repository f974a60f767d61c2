//! `servoctl bench` and `servoctl experiment` are run by binaries of their
//! own, `servod-bench` (crate `bench`) and `servod-experiment` (crate
//! `experiments`), found next to servoctl: they link the control laws and
//! the simulator, servoctl links neither. The arguments after the
//! subcommand go to them unchanged, after the global `--namespace` and
//! `--json`; their exit code is servoctl's (the process is replaced).

use anyhow::{Context, Result};
use clap::Args;
use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;

/// A tool servoctl hands a subcommand to.
#[derive(Debug, Clone, Copy)]
pub struct Tool {
    /// Its binary, next to servoctl.
    pub binary: &'static str,
    /// The package that builds it.
    pub package: &'static str,
}

pub const BENCH: Tool = Tool {
    binary: "servod-bench",
    package: "bench",
};
pub const EXPERIMENT: Tool = Tool {
    binary: "servod-experiment",
    package: "experiments",
};

/// Everything after the subcommand, `--help` included.
#[derive(Debug, Args)]
pub struct ForwardArgs {
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        num_args = 0..,
        value_name = "ARGS"
    )]
    pub args: Vec<OsString>,
}

/// The tool found, and its arguments.
#[derive(Debug)]
pub struct ForwardPlan {
    binary: PathBuf,
    args: Vec<OsString>,
}

/// Finds the tool (building it first under `cargo run`).
pub fn plan(tool: Tool, args: ForwardArgs) -> Result<ForwardPlan> {
    client::binaries::build_package_under_cargo(tool.package, tool.binary)?;
    let binary = client::binaries::sibling_binary(tool.binary)?;
    client::binaries::check_tool(&binary, tool.package)?;
    Ok(ForwardPlan {
        binary,
        args: args.args,
    })
}

/// Replaces servoctl by the tool; returns only when that failed.
pub fn run(plan: &ForwardPlan, namespace: &str, json: bool) -> Result<()> {
    let mut cmd = std::process::Command::new(&plan.binary);
    cmd.arg("--namespace").arg(namespace);
    if json {
        cmd.arg("--json");
    }
    let err = cmd.args(&plan.args).exec();
    Err(err).with_context(|| format!("cannot run {}", plan.binary.display()))
}
