//! `servoctl demo --camera rendered`: the camera in the loop. viper-sim
//! renders its eye-in-hand view of an AprilTag 36h11 board (tag 0, the
//! target's 0.2 m square) at 30 Hz with 10 ms of exposure → publication
//! latency on `<ns>/image`; `servod-vision` (found next to servoctl)
//! detects the tag and publishes the `SensorSample`s servod servoes on.
//!
//! servod-vision states the camera's 30 Hz in every sample
//! (`--camera-rate-hz`), so servod holds a frame for `--stale-frames`
//! periods, pairs it with the joint state of its exposure and predicts
//! between frames (issue 23). servod still runs with
//! `--max-sample-age-ms 100`, the bound for samples that state no period.

use anyhow::{anyhow, Context, Result};
use std::path::{Path, PathBuf};

/// The camera choices of `--camera`.
pub const CHOICES: [&str; 2] = ["none", "rendered"];

/// Sample age servod accepts in a rendered-camera demo, ms.
pub const MAX_SAMPLE_AGE_MS: &str = "100";

/// viper-sim's flags for the rendered camera.
pub fn plant_args() -> Vec<String> {
    [
        "--camera-render",
        "tag",
        "--tag-id",
        "0",
        "--camera-rate-hz",
        "30",
        "--camera-latency-ms",
        "10",
        "--image-noise",
        "1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// servod's extra flags.
pub fn daemon_args() -> Vec<String> {
    vec!["--max-sample-age-ms".into(), MAX_SAMPLE_AGE_MS.into()]
}

/// servod-vision's flags on namespace `ns`.
pub fn vision_args(ns: &str) -> Vec<String> {
    [
        "--namespace",
        ns,
        "--tag-id",
        "0",
        "--tag-size-m",
        "0.2",
        "--camera-rate-hz",
        "30",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// servod-vision next to servoctl (built first under `cargo run`).
pub fn vision_binary() -> Result<PathBuf> {
    if let Some(cargo) = std::env::var_os("CARGO") {
        eprintln!("demo: building servod-vision…");
        let exe = std::env::current_exe().context("cannot locate the servoctl executable")?;
        let release = exe
            .parent()
            .and_then(Path::file_name)
            .is_some_and(|n| n == "release");
        let mut cmd = std::process::Command::new(cargo);
        cmd.args(["build", "--quiet", "-p", "vision", "--bins"]);
        if release {
            cmd.arg("--release");
        }
        let status = cmd
            .status()
            .context("cannot run cargo to build servod-vision")?;
        if !status.success() {
            return Err(anyhow!("cargo build of servod-vision failed ({status})"));
        }
    }
    let path = client::binaries::sibling_binary("servod-vision")?;
    client::binaries::check_binary(
        &path,
        "--camera rendered (servod-vision, `cargo build -p vision`)",
    )?;
    Ok(path)
}
