//! A robot from its URDF through the real binaries: `servod` and
//! `viper-sim` both given `--robot urdf:robots/panda/panda.urdf --base
//! panda_link0 --tip panda_link8` servo the 7-joint Panda to convergence in
//! lockstep, and a bad file or link ends either at start-up with exit code 2
//! and a message naming what is wrong.

use std::time::Duration;
use tests::{temp_file, watch_telemetry, Proc, Rig};

/// The Panda shipped in the repository, as a `--robot` spec.
fn panda_spec() -> String {
    format!(
        "urdf:{}/../robots/panda/panda.urdf",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// Joint positions of the Panda's "ready" pose, rad.
const PANDA_READY: &str = "0,-0.785,0,-2.356,0,1.571,0.785";

/// Simulated seconds of the lockstep run.
const SIM_S: f64 = 4.0;

#[test]
fn servod_and_viper_sim_servo_the_urdf_panda_to_convergence_in_lockstep() {
    let spec = panda_spec();
    let urdf = [
        "--robot",
        spec.as_str(),
        "--base",
        "panda_link0",
        "--tip",
        "panda_link8",
    ];
    let mut rig = Rig::new("urdf-panda");
    let sim = SIM_S.to_string();
    let mut plant = urdf.to_vec();
    plant.extend(["--lockstep", "--sim-duration-s", &sim, "--q0", PANDA_READY]);
    rig.start_plant(&plant);
    let mut daemon = urdf.to_vec();
    let cfg = temp_file(
        "urdf_robot.toml",
        "scheme = \"classic\"\n[schemes.classic]\nlambda = 1.5\n",
    );
    let cfg = cfg.to_str().expect("utf-8");
    daemon.extend(["--lockstep", "--config", cfg]);
    rig.start_daemon(&daemon);
    let telemetry = watch_telemetry(&rig.ns);
    let (first, last) = rig.finish_lockstep_run(&telemetry, Duration::from_secs(120));
    assert!(first > 10.0, "the start is away from the goal: {first} px");
    assert_eq!(
        last.fault, 0,
        "no fault at the end (model matches the plant)"
    );
    assert!(
        last.error_px.is_finite() && last.error_px < 1.0,
        "classic IBVS on the URDF Panda converges: final error {} px",
        last.error_px
    );
}

/// Runs `name` with a robot that cannot load; returns (exit code, stderr).
fn refused(name: &str, base: &str, tip: &str) -> (Option<i32>, String) {
    let spec = panda_spec();
    let ns = tests::unique_namespace("urdf-bad");
    let args: Vec<String> = [
        "--namespace",
        &ns,
        "--robot",
        &spec,
        "--base",
        base,
        "--tip",
        tip,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut p = Proc::spawn(name, &args);
    let status = p.wait_exit(Duration::from_secs(30));
    (status.and_then(|s| s.code()), p.stderr())
}

#[test]
fn an_unknown_base_or_tip_link_ends_servod_and_viper_sim_with_exit_2_naming_the_link() {
    for name in ["servod", "viper-sim"] {
        for (base, tip, bad) in [
            ("panda_base_typo", "panda_link8", "panda_base_typo"),
            ("panda_link0", "panda_tip_typo", "panda_tip_typo"),
        ] {
            let (code, stderr) = refused(name, base, tip);
            assert_eq!(code, Some(2), "{name}: exit 2 for link {bad}: {stderr}");
            assert!(
                stderr.contains(bad),
                "{name}: the message names `{bad}`: {stderr}"
            );
        }
    }
}

#[test]
fn a_missing_urdf_file_ends_servod_and_viper_sim_with_exit_2_naming_the_file() {
    for name in ["servod", "viper-sim"] {
        let ns = tests::unique_namespace("urdf-missing");
        let args: Vec<String> = [
            "--namespace",
            &ns,
            "--robot",
            "urdf:/nonexistent/arm.urdf",
            "--base",
            "a",
            "--tip",
            "b",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let mut p = Proc::spawn(name, &args);
        let code = p.wait_exit(Duration::from_secs(30)).and_then(|s| s.code());
        let stderr = p.stderr();
        assert_eq!(code, Some(2), "{name}: exit 2: {stderr}");
        assert!(
            stderr.contains("/nonexistent/arm.urdf"),
            "{name}: the message names the file: {stderr}"
        );
    }
}
