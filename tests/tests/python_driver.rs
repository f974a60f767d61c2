//! A plant written in Python on the `servod` package
//! (`python/tests/static_driver.py`, a 6-joint fake arm whose camera sees a
//! fixed target) is served by the real servod through iceoryx2: servoing
//! commands answer its samples; killed, it gets zero commands within 2 ticks
//! of its samples going stale; NaN it publishes is refused (zero velocity,
//! named fault, counted) and servoing resumes. The README's 30-line
//! example driver (`python/examples/minimal_driver.py`) is served as the
//! URDF Panda and answers `plant_control`.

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

/// The README's 30-line driver, as shipped: a fake Panda with no camera.
const MINIMAL: &str = "python/examples/minimal_driver.py";

#[test]
fn the_30_line_example_driver_is_served_by_servod_as_the_urdf_panda_and_answers_plant_control() {
    use shm_types::{fault, PlantRequest, PlantRequestCode};
    let root = python::workspace_root();
    let text = std::fs::read_to_string(root.join(MINIMAL)).expect("the example driver");
    assert!(
        text.lines().count() <= 30,
        "the example driver is 30 lines or fewer"
    );
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    assert!(
        readme.contains(&text),
        "README.md shows {MINIMAL} verbatim (copy it into \"Drive your own robot\")"
    );
    let _serial = one_at_a_time();
    let mut rig = Rig::new("py-minimal");
    rig.plant = Some(python::spawn(MINIMAL, std::slice::from_ref(&rig.ns)));
    let urdf = root.join("robots/panda/panda.urdf");
    let spec = format!("urdf:{}", urdf.display());
    rig.start_daemon(&[
        "--robot",
        &spec,
        "--base",
        "panda_link0",
        "--tip",
        "panda_link8",
        "--scheme",
        "classic",
    ]);
    rig.wait_ready(Duration::from_secs(30));
    let cmds = watch_commands(&rig.ns);
    // Its samples pass every check but the camera's: it sees no point.
    let answered = cmds.wait_for(
        now_ns(),
        Duration::from_secs(20),
        "a command answering the driver's samples",
        |c| c.joint_seq > 0 && c.fault == fault::NOT_ENOUGH_POINTS,
    );
    assert_eq!(
        tests::max_abs(&answered.dq),
        0.0,
        "no visible point: zero velocity"
    );
    let s = rig.servoctl_json(&["status"]);
    assert_eq!(
        s["rejected_samples"].as_u64(),
        Some(0),
        "servod accepts the driver's samples (version, limits, model): {s}"
    );
    let req = PlantRequest {
        code: PlantRequestCode::Status.code(),
        id: 7,
        ..Default::default()
    };
    let r = tests::plant_request(&rig.ns, req);
    assert_eq!(r.code, 0, "Status is answered (Ok): {}", r.message);
    assert_eq!(r.id, 7, "the response names its request");
    assert_eq!(
        r.joint_state.n_joints, 7,
        "the response carries the driver's 7-joint state"
    );
}
