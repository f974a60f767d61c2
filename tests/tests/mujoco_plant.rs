//! servod and the MuJoCo Panda plant (Python, `plants/mujoco/plant.py`)
//! through iceoryx2, as servod and viper-sim: servoing converges on the
//! 7-joint arm read from its URDF, a killed Python plant gets zero commands
//! within 2 ticks of its samples going stale, and NaN published by the
//! Python driver is refused (zero velocity, named fault, then resumed).

use std::sync::{Mutex, MutexGuard};
use std::time::Duration;
use tests::{now_ns, python, watch_commands, Rig};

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

#[test]
#[ignore = "needs servod --robot urdf (issue 15: joints + urdf branches)"]
fn servod_servoes_the_mujoco_panda_to_the_target_in_lockstep() {
    let mut rig = Rig::new("mj-converge");
    start(&mut rig, &["--lockstep"], &["--lockstep"]);
    rig.servoctl_json(&["switch", "classic"]);
    let s = rig.wait_status(Duration::from_secs(240), "converged below 0.5 px", |s| {
        s["fault_bits"] == 0 && s["error_px"].as_f64().is_some_and(|e| e < 0.5)
    });
    let ticks = s["ticks"].as_u64().unwrap_or(0);
    eprintln!(
        "mujoco-panda: converged to {:.3} px after {ticks} ticks ({:.2} s simulated)",
        s["error_px"].as_f64().unwrap_or(f64::NAN),
        ticks as f64 * 1e-3
    );
    assert!(
        ticks > 100,
        "convergence took a real servo run, not one tick: {s}"
    );
    if let Some(p) = rig.plant.as_mut() {
        assert!(
            p.child.try_wait().ok().flatten().is_none(),
            "the plant is still running"
        );
    }
}

#[test]
#[ignore = "needs servod --robot urdf (issue 15: joints + urdf branches)"]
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
#[ignore = "needs servod --robot urdf (issue 15: joints + urdf branches)"]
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
