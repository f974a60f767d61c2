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

/// The robot flags of servod and viper-sim for the Panda URDF at `spec`,
/// panda_link0 → panda_link8.
fn panda_flags(spec: &str) -> [&str; 6] {
    [
        "--robot",
        spec,
        "--base",
        "panda_link0",
        "--tip",
        "panda_link8",
    ]
}

/// Joint positions of the Panda's "ready" pose, rad.
const PANDA_READY: &str = "0,-0.785,0,-2.356,0,1.571,0.785";

/// Simulated seconds of the lockstep run.
const SIM_S: f64 = 4.0;

#[test]
fn servod_and_viper_sim_servo_the_urdf_panda_to_convergence_in_lockstep() {
    let spec = panda_spec();
    let urdf = panda_flags(&spec);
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

/// Stops the daemon with SIGINT; it must exit 0 (zero velocity, file finished).
fn stop_daemon(rig: &mut Rig) {
    let d = rig.daemon.as_mut().expect("daemon started");
    d.signal(libc::SIGINT);
    let status = d.wait_exit(Duration::from_secs(20));
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(0),
        "servod stops cleanly: {}",
        d.stderr()
    );
}

#[test]
fn a_recording_of_the_urdf_panda_replays_bit_for_bit_without_its_file() {
    let shipped = format!("{}/../robots/panda/panda.urdf", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&shipped).expect("the shipped URDF");
    // A copy that is gone by the time of the replay: the header must hold it.
    let copy = temp_file("replay-panda.urdf", &text);
    let spec = format!("urdf:{}", copy.display());
    let rec = temp_file("urdf-panda.mcap", "");
    let rec_s = rec.to_str().expect("utf-8").to_string();
    let urdf = panda_flags(&spec);
    let mut rig = Rig::new("urdf-replay");
    let mut plant = urdf.to_vec();
    plant.extend(["--lockstep", "--sim-duration-s", "1.5", "--q0", PANDA_READY]);
    rig.start_plant(&plant);
    let mut daemon = urdf.to_vec();
    daemon.extend(["--lockstep", "--scheme", "classic", "--record", &rec_s]);
    rig.start_daemon(&daemon);
    let telemetry = watch_telemetry(&rig.ns);
    rig.finish_lockstep_run(&telemetry, Duration::from_secs(120));
    stop_daemon(&mut rig);
    std::fs::remove_file(&copy).expect("remove the URDF copy");

    let commands = daemon::record::replay::read_commands(&rec).expect("read the recording");
    let servoing = commands
        .iter()
        .filter(|c| c.fault == 0 && c.dq[..7].iter().any(|v| *v != 0.0))
        .count();
    assert!(
        servoing > 1000,
        "the recording holds the Panda servoed on seven joints ({servoing} of {} commands)",
        commands.len()
    );
    let out = std::process::Command::new(tests::bin("servod"))
        .args(["replay", "--json"])
        .arg(&rec)
        .output()
        .expect("run servod replay");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "servod replay printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert_eq!(
        out.status.code(),
        Some(0),
        "the URDF recording replays exactly with its file gone: {report}"
    );
    assert_eq!(report["matched"], true, "every command matches: {report}");
    assert_eq!(
        report["commands_compared"].as_u64(),
        Some(commands.len() as u64),
        "every command compared: {report}"
    );
    let sum = daemon::record::header::sha256_hex(&text);
    let robot = report["robot"].as_str().unwrap_or_default();
    assert!(
        robot.contains(&sum) && robot.contains("panda_link8"),
        "the report names the URDF by its SHA-256 and links: {report}"
    );
    let _ = std::fs::remove_file(&rec);
}

/// The last telemetry of a lockstep run of 0.5 s: servod with `daemon`,
/// viper-sim with `plant` (both beside the Panda's robot flags).
fn last_telemetry(label: &str, daemon: &[&str], plant: &[&str]) -> shm_types::Telemetry {
    let mut rig = Rig::new(label);
    let mut p = vec!["--lockstep", "--sim-duration-s", "0.5", "--q0", PANDA_READY];
    p.extend(plant);
    rig.start_plant(&p);
    let mut d = vec!["--lockstep", "--scheme", "classic"];
    d.extend(daemon);
    rig.start_daemon(&d);
    let telemetry = watch_telemetry(&rig.ns);
    // Not `finish_lockstep_run`: a faulted run publishes no image error.
    let plant = rig.plant.as_mut().expect("plant");
    let status = plant.wait_exit(Duration::from_secs(60));
    assert!(
        status.is_some_and(|s| s.success()),
        "viper-sim ends its 0.5 s: {}",
        plant.stderr()
    );
    std::thread::sleep(Duration::from_millis(200));
    telemetry.latest().expect("servod published telemetry")
}

#[test]
fn one_file_with_narrowed_limits_serves_servod_and_viper_sim_and_a_wider_plant_is_a_mismatch() {
    let shipped = format!("{}/../robots/panda", env!("CARGO_MANIFEST_DIR"));
    let text = format!(
        "robot = \"urdf:{shipped}/panda.urdf\"\nbase_link = \"panda_link0\"\ntip_link = \"panda_link8\"\n\
         [limits]\nq_max = [2.8, 1.7, 2.8, -0.1, 2.8, 3.7, 2.5]\n"
    );
    let file = temp_file("panda-narrow.toml", &text);
    let file = file.to_str().expect("utf-8");
    let both = last_telemetry("limits-both", &["--config", file], &["--config", file]);
    assert_eq!(
        both.fault,
        0,
        "servod and viper-sim read the same narrowed limits: no fault ({})",
        shm_types::fault::describe(both.fault)
    );
    let spec = format!("urdf:{shipped}/panda.urdf");
    let links = panda_flags(&spec);
    let wider = last_telemetry("limits-wider", &["--config", file], &links);
    assert_ne!(
        wider.fault & shm_types::fault::MODEL_MISMATCH,
        0,
        "a plant publishing the URDF's wider q7 limit is a model-mismatch for the narrowed servod ({})",
        shm_types::fault::describe(wider.fault)
    );
}
