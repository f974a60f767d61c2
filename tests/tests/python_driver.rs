//! A plant written in Python on the `servod` package
//! (`python/tests/static_driver.py`, a 6-joint fake arm whose camera sees a
//! fixed target) is served by the real servod through iceoryx2: servoing
//! commands answer its samples; killed, it gets zero commands within 2 ticks
//! of its samples going stale; NaN it publishes is refused (zero velocity,
//! named fault, counted) and servoing resumes.

use std::sync::{Mutex, MutexGuard};
use std::time::Duration;
use tests::{now_ns, python, watch_commands, Rig};

const DRIVER: &str = "python/tests/static_driver.py";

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
    let moving = python::wait_servoing(&cmds, "servoing the Python plant");
    assert!(
        moving.joint_seq > 0,
        "the command answers a sample of the Python plant"
    );
    let late = python::kill_plant_and_check_zero(&mut rig, &cmds);
    eprintln!(
        "fault-matrix | python driver SIGKILL → joint-stale,sensor-stale | {late} ticks late"
    );
}

#[test]
fn nan_from_a_python_driver_is_refused_with_zero_velocity_and_servoing_resumes() {
    let _serial = one_at_a_time();
    let rig = start("py-nan", &["--nan-at", "4", "--nan-for", "1.5"]);
    let cmds = watch_commands(&rig.ns);
    let since = now_ns();
    python::wait_servoing(&cmds, "servoing the Python plant");
    let late = python::check_nan_refused_and_resumed(&rig, &cmds, since);
    eprintln!("fault-matrix | python driver NaN q → non-finite-input | {late} ticks late");
}
