//! A plant written in Python on the `servod` package
//! (`python/tests/static_driver.py`, a 6-joint fake arm whose camera sees a
//! fixed target) is served by the real servod through iceoryx2: servoing
//! commands answer its samples; killed, it gets zero commands within 2 ticks
//! of its samples going stale; NaN it publishes is refused (zero velocity,
//! named fault, counted) and servoing resumes.

use shm_types::fault;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;
use tests::{detection, max_abs, now_ns, python, watch_commands, Rig};

const DRIVER: &str = "python/tests/static_driver.py";
const MAX_AGE_NS: u64 = 20_000_000;
const MAX_TICKS_LATE: u64 = 2;

fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn start(label: &str, driver_extra: &[&str]) -> Rig {
    let mut rig = Rig::new(label);
    let mut args = vec![rig.ns.clone()];
    args.extend(driver_extra.iter().map(|s| s.to_string()));
    rig.plant = Some(python::spawn(DRIVER, &args));
    rig.start_daemon(&["--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(30));
    rig
}

#[test]
fn a_python_driver_is_served_by_servod_and_once_killed_gets_zero_commands_within_2_ticks() {
    let _serial = one_at_a_time();
    let mut rig = start("py-kill", &[]);
    let cmds = watch_commands(&rig.ns);
    let since = now_ns();
    let moving = cmds.wait_for(
        since,
        Duration::from_secs(20),
        "servoing the Python plant",
        |c| c.fault == 0 && max_abs(&c.dq) > 0.0,
    );
    assert!(
        moving.joint_seq > 0,
        "the command answers a sample of the Python plant"
    );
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
    assert!(
        all.iter().all(|c| c.fault == 0 || max_abs(&c.dq) == 0.0),
        "every flagged command is zero"
    );
    eprintln!(
        "fault-matrix | python driver SIGKILL → joint-stale,sensor-stale | {} ticks late",
        d.ticks_late
    );
}

#[test]
fn nan_from_a_python_driver_is_refused_with_zero_velocity_and_servoing_resumes() {
    let _serial = one_at_a_time();
    let rig = start("py-nan", &["--nan-at", "4", "--nan-for", "1.5"]);
    let cmds = watch_commands(&rig.ns);
    let since = now_ns();
    cmds.wait_for(
        since,
        Duration::from_secs(20),
        "servoing the Python plant",
        |c| c.fault == 0 && max_abs(&c.dq) > 0.0,
    );
    let first = cmds.wait_for(since, Duration::from_secs(20), "NaN refused", |c| {
        c.fault & fault::NON_FINITE != 0
    });
    assert_eq!(
        max_abs(&first.dq),
        0.0,
        "a refused sample yields zero velocity"
    );
    let s = rig.servoctl_json(&["status"]);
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
    assert!(back.tick > first.tick, "resumed after the NaN window");
    let all = cmds.since(since);
    assert!(
        all.iter().all(|c| c.fault == 0 || max_abs(&c.dq) == 0.0),
        "no motion while samples are refused"
    );
    let d = detection(&all, since, fault::NON_FINITE, |c| c.joint_stamp_ns)
        .expect("a flagged command was recorded");
    assert!(
        d.ticks_late <= MAX_TICKS_LATE,
        "{} commands computed from NaN samples went out unflagged",
        d.ticks_late
    );
}
