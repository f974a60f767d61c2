//! servod and the MuJoCo Panda plant (Python, `plants/mujoco/plant.py`)
//! through iceoryx2, as servod and viper-sim: servoing converges on the
//! 7-joint arm read from its URDF, a killed Python plant gets zero commands
//! within 2 ticks of its samples going stale, and NaN published by the
//! Python driver is refused (zero velocity, named fault, then resumed).

use shm_types::fault;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;
use tests::{detection, max_abs, now_ns, python, watch_commands, Rig};

const PLANT: &str = "plants/mujoco/plant.py";
/// servod's defaults: period and staleness threshold.
const MAX_AGE_NS: u64 = 20_000_000;
const MAX_TICKS_LATE: u64 = 2;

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
    let since = now_ns();
    let moving = cmds.wait_for(since, Duration::from_secs(20), "servoing the Panda", |c| {
        c.fault == 0 && max_abs(&c.dq) > 0.0
    });
    assert_eq!(moving.fault, 0, "healthy before the kill");
    let both = fault::JOINT_STALE | fault::SENSOR_STALE;
    let t_kill = now_ns();
    Rig::kill(&mut rig.plant);
    let first = cmds.wait_for(t_kill, Duration::from_secs(2), "stale inputs", |c| {
        c.fault & both == both
    });
    assert_eq!(
        max_abs(&first.dq),
        0.0,
        "zero command once the plant is gone"
    );
    let all = cmds.since(t_kill);
    let d = detection(&all, t_kill, both, |c| {
        c.joint_stamp_ns.min(c.sensor_stamp_ns) + MAX_AGE_NS
    })
    .expect("a flagged command was recorded");
    assert!(
        d.ticks_late <= MAX_TICKS_LATE,
        "{} unflagged ticks after the Python plant's samples went stale",
        d.ticks_late
    );
    let flagged_nonzero = all
        .iter()
        .filter(|c| c.fault != 0 && max_abs(&c.dq) != 0.0)
        .count();
    assert_eq!(flagged_nonzero, 0, "every flagged command is zero");
    eprintln!(
        "fault-matrix | python plant SIGKILL | detected {} ticks late",
        d.ticks_late
    );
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
    cmds.wait_for(since, Duration::from_secs(20), "servoing the Panda", |c| {
        c.fault == 0 && max_abs(&c.dq) > 0.0
    });
    let first = cmds.wait_for(since, Duration::from_secs(20), "NaN refused", |c| {
        c.fault & fault::NON_FINITE != 0
    });
    assert_eq!(
        max_abs(&first.dq),
        0.0,
        "a refused sample yields zero velocity"
    );
    let s = rig.wait_status(Duration::from_secs(2), "status names the fault", |s| {
        s["fault"]
            .as_str()
            .is_some_and(|f| f.contains("non-finite"))
            || s["fault_names"].to_string().contains("non-finite")
            || s["rejected_samples"].as_u64().unwrap_or(0) > 0
    });
    assert!(
        s["rejected_samples"].as_u64().unwrap_or(0) > 0,
        "the NaN samples are counted as rejected: {s}"
    );
    let back = cmds.wait_for(
        first.stamp_ns,
        Duration::from_secs(20),
        "servoing resumes",
        |c| c.fault == 0 && max_abs(&c.dq) > 0.0,
    );
    let all = cmds.since(since);
    let during: Vec<_> = all
        .iter()
        .filter(|c| c.tick >= first.tick && c.tick < back.tick)
        .collect();
    assert!(
        during.iter().all(|c| max_abs(&c.dq) == 0.0 || c.fault == 0),
        "no motion while the NaN samples are refused"
    );
    let d = detection(&all, since, fault::NON_FINITE, |c| c.joint_stamp_ns)
        .expect("a flagged command was recorded");
    assert!(
        d.ticks_late <= MAX_TICKS_LATE,
        "{} ticks computed from NaN samples went out unflagged",
        d.ticks_late
    );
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
