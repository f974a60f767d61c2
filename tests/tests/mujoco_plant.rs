//! servod and the MuJoCo Panda plant (Python, `plants/mujoco/plant.py`)
//! through iceoryx2, as servod and viper-sim: servoing converges on the
//! 7-joint arm read from its URDF, a killed Python plant gets zero commands
//! within 2 ticks of its samples going stale, and NaN published by the
//! Python driver is refused (zero velocity, named fault, then resumed).

use std::sync::{Mutex, MutexGuard};
use std::time::Duration;
use tests::{now_ns, python, temp_file, watch_commands, watch_telemetry, Rig};

const PLANT: &str = "plants/mujoco/plant.py";

/// Real-time rigs one at a time: two side by side on 2 cores measure each other.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// servod's flags for the Panda of the MuJoCo plant (URDF chain + camera mount).
fn servod_args(extra: &[&str]) -> Vec<String> {
    let root = python::workspace_root();
    let mut v: Vec<String> = vec![
        "--robot".into(),
        format!("urdf:{}", root.join("robots/panda/panda.urdf").display()),
        "--base".into(),
        "panda_link0".into(),
        "--tip".into(),
        "panda_link8".into(),
        "--config".into(),
        root.join("plants/mujoco/servod-panda.toml")
            .display()
            .to_string(),
    ];
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn start(rig: &mut Rig, plant_extra: &[&str], daemon_extra: &[&str]) {
    let mut plant_args = vec!["--namespace".to_string(), rig.ns.clone()];
    plant_args.extend(plant_extra.iter().map(|s| s.to_string()));
    rig.plant = Some(python::spawn(PLANT, &plant_args));
    let args = servod_args(daemon_extra);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    rig.start_daemon(&refs);
    rig.wait_ready(Duration::from_secs(30));
}

fn plant_stderr(rig: &mut Rig) -> String {
    rig.plant.as_mut().map(|p| p.stderr()).unwrap_or_default()
}

/// Simulated seconds of the lockstep run: classic IBVS (λ = 1.5 /s in
/// servod-panda.toml) brings the Panda from about 105 px to below 0.5 px in
/// about 4 s of simulated time from the plant's start pose.
const SIM_S: f64 = 5.0;
/// Final image error the run must reach, px.
const CONVERGED_PX: f64 = 0.5;

#[test]
fn servod_servoes_the_mujoco_panda_to_the_target_in_lockstep() {
    let _serial = one_at_a_time();
    let mut rig = Rig::new("mj-converge");
    let stats = temp_file(&format!("{}.json", rig.ns), "");
    let sim = SIM_S.to_string();
    let stats_arg = stats.to_str().expect("utf-8 temp path");
    start(
        &mut rig,
        &["--lockstep", "--duration", &sim, "--stats-out", stats_arg],
        &["--lockstep", "--scheme", "classic"],
    );
    let telemetry = watch_telemetry(&rig.ns);
    let (first, last) = rig.finish_lockstep_run(&telemetry, Duration::from_secs(180));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).expect("the plant wrote its report"))
            .expect("the plant's report is JSON");
    eprintln!(
        "mujoco-panda: {first:.1} px → {:.3} px in {SIM_S} s simulated; plant report {report}",
        last.error_px
    );
    assert!(first > 20.0, "the start is away from the goal: {first} px");
    assert_eq!(last.fault, 0, "no fault at the end: {last:?}");
    assert!(
        last.error_px.is_finite() && last.error_px < CONVERGED_PX,
        "classic IBVS on the MuJoCo Panda converges below {CONVERGED_PX} px: final error {} px",
        last.error_px
    );
    let cycles = report["cycles"].as_u64().unwrap_or(0);
    assert_eq!(
        cycles,
        (SIM_S * 1e3).round() as u64,
        "one MuJoCo period per servod command, {SIM_S} s of them: {report}"
    );
    assert_eq!(
        report["commands_applied"].as_u64(),
        Some(cycles),
        "every period applied the command answering its sample: {report}"
    );
    let tracking = &report["velocity_tracking"];
    let reference = tracking["reference_max_rad_s"].as_f64().unwrap_or(0.0);
    let error = tracking["error_max_rad_s"].as_f64().unwrap_or(f64::NAN);
    assert!(
        reference > 0.05,
        "servod commanded real joint motion: {tracking}"
    );
    assert!(
        error > 0.0 && error < 0.5 * reference,
        "the joints follow the commands through MuJoCo's dynamics (a velocity servo: \
         some lag, bounded), not by integration: {tracking}"
    );
}

#[test]
fn a_killed_python_plant_gets_zero_commands_within_2_ticks_of_its_samples_going_stale() {
    let _serial = one_at_a_time();
    let mut rig = Rig::new("mj-kill");
    start(&mut rig, &[], &[]);
    let cmds = watch_commands(&rig.ns);
    rig.servoctl_json(&["switch", "classic"]);
    python::wait_servoing(&cmds, "servoing the Panda");
    let late = python::kill_plant_and_check_zero(&mut rig, &cmds);
    eprintln!("fault-matrix | MuJoCo plant SIGKILL | {late} ticks late");
}

#[test]
fn nan_joint_positions_from_the_python_driver_are_refused_and_servoing_resumes() {
    let _serial = one_at_a_time();
    let mut rig = Rig::new("mj-nan");
    start(
        &mut rig,
        &["--publish-nan-at", "6", "--publish-nan-for", "1.5"],
        &[],
    );
    let cmds = watch_commands(&rig.ns);
    rig.servoctl_json(&["switch", "classic"]);
    let since = now_ns();
    python::wait_servoing(&cmds, "servoing the Panda");
    python::check_nan_refused_and_resumed(&rig, &cmds, since);
    let alive = rig
        .plant
        .as_mut()
        .is_some_and(|p| p.child.try_wait().ok().flatten().is_none());
    assert!(
        alive,
        "the Python plant kept running: {}",
        plant_stderr(&mut rig)
    );
}
