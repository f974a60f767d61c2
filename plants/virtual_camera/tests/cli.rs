//! servod-virtual-camera refuses bad settings with the flag named, before
//! it opens a service. (These tests also make `cargo test` build the binary
//! that the Franka tests start.)

use std::process::{Command, Output};

fn camera(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_servod-virtual-camera"))
        .args(args)
        .output()
        .expect("start servod-virtual-camera")
}

fn refused(args: &[&str], names: &str) {
    let out = camera(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?}: exit code 2; {stderr}"
    );
    assert!(
        stderr.contains(names),
        "{args:?}: the error names {names}: {stderr}"
    );
}

#[test]
fn bad_rates_latencies_and_configurations_are_refused() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../franka/camera-fr3.toml");
    refused(&["--config", config, "--rate-hz", "0"], "--rate-hz");
    refused(&["--config", config, "--rate-hz", "NaN"], "--rate-hz");
    refused(&["--config", config, "--latency-ms=-1"], "--latency-ms");
    refused(&["--config", "/nonexistent/viper.toml"], "cannot read");
    let dir = std::env::temp_dir().join(format!("vcam-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("bad.toml");
    // The FR3 scene with a negative focal length.
    let text = std::fs::read_to_string(config).expect("read the FR3 scene");
    assert!(text.contains("px = 800.0"));
    std::fs::write(&bad, text.replace("px = 800.0", "px = -800.0")).expect("write");
    // A 7-joint arm, so that the focal length is what is refused.
    let urdf = format!(
        "urdf:{}/../../robots/panda/panda.urdf",
        env!("CARGO_MANIFEST_DIR")
    );
    let bad = bad.to_str().expect("utf-8");
    let arm = [
        "--robot",
        &urdf,
        "--base",
        "panda_link0",
        "--tip",
        "panda_link8",
    ];
    refused(&[&["--config", bad], &arm[..]].concat(), "px, py");
    std::fs::remove_dir_all(&dir).ok();
}
