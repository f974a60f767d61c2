//! The servod and viper-sim binaries `demo` and `bench` start: the flags
//! that name them, and where they are found (next to servoctl).

use crate::rpc::Refused;
use anyhow::{anyhow, Context, Result};
use clap::Args;
use std::path::{Path, PathBuf};

/// The binaries of the pair `demo` and `bench` start, one spelling for
/// both commands.
#[derive(Debug, Clone, Args)]
pub struct PairBinaries {
    /// servod binary (default: next to servoctl).
    #[arg(long, value_name = "PATH")]
    pub servod: Option<PathBuf>,
    /// viper-sim binary (default: next to servoctl).
    #[arg(long, value_name = "PATH")]
    pub viper_sim: Option<PathBuf>,
}

/// `name` in the directory of the running executable.
pub fn sibling_binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the servoctl executable")?;
    let dir = exe
        .parent()
        .ok_or_else(|| anyhow!("servoctl has no parent directory"))?;
    Ok(dir.join(name))
}

/// Under `cargo run` (cargo sets `CARGO` for the program it runs), builds
/// `servod` and `viper-sim` in servoctl's own profile first, so the README's
/// one command works on a fresh checkout and never runs stale binaries.
pub fn build_siblings_under_cargo(extra: &[&str]) -> Result<()> {
    let mut packages = vec!["daemon", "sim_plant"];
    packages.extend_from_slice(extra);
    cargo_build(&packages, "servod and viper-sim")
}

/// Under `cargo run`, builds the binaries of `package` (the tool `what`) in
/// servoctl's own profile first.
pub fn build_package_under_cargo(package: &str, what: &str) -> Result<()> {
    cargo_build(&[package], what)
}

/// `cargo build --bins` of `packages` in the running executable's profile,
/// when run by cargo; nothing otherwise.
fn cargo_build(packages: &[&str], what: &str) -> Result<()> {
    let Some(cargo) = std::env::var_os("CARGO") else {
        return Ok(());
    };
    let exe = std::env::current_exe().context("cannot locate the servoctl executable")?;
    let profile = exe
        .parent()
        .and_then(|d| d.file_name())
        .and_then(|n| n.to_str())
        .unwrap_or("debug");
    let mut cmd = std::process::Command::new(cargo);
    cmd.args(["build", "--quiet", "--bins"]);
    for p in packages {
        cmd.args(["-p", p]);
    }
    match profile {
        "debug" => {}
        "release" => {
            cmd.arg("--release");
        }
        other => {
            cmd.args(["--profile", other]);
        }
    }
    eprintln!("building {what} ({profile})…");
    let status = cmd
        .status()
        .with_context(|| format!("cannot run cargo to build {what}"))?;
    if !status.success() {
        return Err(anyhow!("cargo build of {what} failed ({status})"));
    }
    Ok(())
}

/// Checks that the tool `path` of `package` was built next to servoctl.
pub fn check_tool(path: &Path, package: &str) -> Result<()> {
    if path.is_file() {
        return Ok(());
    }
    Err(anyhow!(
        "{} not found (looked for {}): build it next to servoctl (`cargo build -p {package}`)",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("tool"),
        path.display()
    ))
}

/// Checks that a binary exists, with a hint on how to get it.
pub fn check_binary(path: &Path, flag: &str) -> Result<()> {
    if path.is_file() {
        Ok(())
    } else {
        Err(Refused::local(format!(
            "{} not found (looked for {}): build it next to servoctl (`cargo build -p daemon -p sim_plant`) or pass {flag} PATH",
            path.file_name().and_then(|n| n.to_str()).unwrap_or("binary"),
            path.display()
        ))
        .into())
    }
}

/// The `servod` and `viper-sim` binaries to start: as given, else next to
/// servoctl; both must exist.
pub fn resolve_binaries(given: &PairBinaries) -> Result<(PathBuf, PathBuf)> {
    let servod = match &given.servod {
        Some(p) => p.clone(),
        None => sibling_binary("servod")?,
    };
    let viper_sim = match &given.viper_sim {
        Some(p) => p.clone(),
        None => sibling_binary("viper-sim")?,
    };
    check_binary(&servod, "--servod")?;
    check_binary(&viper_sim, "--viper-sim")?;
    Ok((servod, viper_sim))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_binaries_are_reported_with_the_flag_to_fix_it() {
        let err = check_binary(Path::new("/nonexistent/servod"), "--servod").expect_err("missing");
        let msg = err.to_string();
        assert!(
            msg.contains("/nonexistent/servod") && msg.contains("--servod"),
            "{msg}"
        );
    }
}
