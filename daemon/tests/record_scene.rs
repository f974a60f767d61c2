//! The 3D view of a recording draws the arm servod runs: a URDF Panda
//! recorded with its configured model has seven link frames in
//! `/servod/tf` whose chain equals fMe of the recorded joints, and one
//! link body per link in `/servod/scene`; recorded without the model, it
//! gets no arm (never a Viper's).

use daemon::config::RobotChoice;
use daemon::controller::{Controller, ControllerConfig};
use daemon::record::{self, Header};
use kinematics::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use kinematics::MAX_DOF;
use serde_json::Value;
use servo::task::TaskConfig;
use servod_schemas::scene::RobotModels;
use shm_types::{JointState, SensorSample};
use sim_plant::{Plant, PlantConfig, Stamp};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const TICKS: u64 = 300;

fn panda_path() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf").to_string()
}

fn panda_choice() -> RobotChoice {
    RobotChoice {
        spec: format!("urdf:{}", panda_path()).parse().expect("spec"),
        base_link: Some("panda_link0".into()),
        tip_link: Some("panda_link8".into()),
        limits: Default::default(),
    }
}

fn temp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servod-scene-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// Records `TICKS` ticks of the URDF Panda plant servoed by `classic`.
fn record_panda(path: &Path, arm: RobotModels) {
    let config = ControllerConfig {
        initial_scheme: "classic".into(),
        ..ControllerConfig::default()
    };
    let header = Header::new(config.clone(), TaskConfig::default(), Vec::new());
    let mut ctl = Controller::new(config, TaskConfig::default()).expect("controller");
    let panda = panda_choice().load().expect("the Panda URDF");
    ctl.set_robot(panda.code, panda.model);
    let (mut rec, writer) =
        record::writer::start_drawing(path, &header, arm).expect("start recording");
    let mut plant = Plant::new(PlantConfig {
        robot: format!("urdf:{}", panda_path()),
        base_link: Some("panda_link0".into()),
        tip_link: Some("panda_link8".into()),
        ..PlantConfig::default()
    })
    .expect("the Panda plant");
    plant.set_lockstep(true);
    let (mut joint, mut sensor): (Option<JointState>, Option<SensorSample>) = (None, None);
    for k in 0..TICKS {
        let now = 5_000_000_000 + k * 1_000_000;
        let out = plant.sample(Stamp {
            seq: k + 1,
            stamp_ns: now,
        });
        (joint, sensor) = (out.joint.or(joint), out.sensor.or(sensor));
        let cmd = *ctl.step(now, joint.as_ref(), sensor.as_ref());
        rec.tick(now, joint.as_ref(), sensor.as_ref(), &ctl);
        plant.step(Some(&cmd), 1e-3);
        if k % 64 == 0 {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }
    drop(rec);
    writer.finish().expect("finish recording");
}

/// The JSON messages of the file, by topic, in order.
fn json_messages(path: &Path) -> BTreeMap<String, Vec<(u64, Value)>> {
    let bytes = std::fs::read(path).expect("read recording");
    let mut by_topic: BTreeMap<String, Vec<(u64, Value)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("MCAP") {
        let m = m.expect("message");
        if m.channel.message_encoding == "json" {
            let v = serde_json::from_slice(&m.data).expect("JSON");
            by_topic
                .entry(m.channel.topic.clone())
                .or_default()
                .push((m.log_time, v));
        }
    }
    by_topic
}

fn isometry(t: &Value) -> Isometry3<f64> {
    let f = |v: &Value| v.as_f64().expect("number");
    let (p, r) = (&t["translation"], &t["rotation"]);
    Isometry3::from_parts(
        Translation3::new(f(&p["x"]), f(&p["y"]), f(&p["z"])),
        UnitQuaternion::from_quaternion(Quaternion::new(
            f(&r["w"]),
            f(&r["x"]),
            f(&r["y"]),
            f(&r["z"]),
        )),
    )
}

#[test]
fn a_recorded_urdf_panda_is_drawn_with_its_own_links_and_f_m_e() {
    let path = temp_path("panda.mcap");
    let arm = RobotModels::new(Some(panda_choice().load_arm().expect("the Panda")));
    record_panda(&path, arm);
    let msgs = json_messages(&path);
    let tf = &msgs["/servod/tf"];
    assert!(tf.len() >= 5, "3D frames at 30 Hz: {}", tf.len());
    let telemetry: BTreeMap<u64, &Value> = msgs["/servod/telemetry"]
        .iter()
        .map(|(t, v)| (*t, v))
        .collect();
    let panda = panda_choice().load().expect("the Panda URDF").model;
    for (log_time, m) in tf {
        let transforms = m["transforms"].as_array().expect("transforms");
        let children: Vec<&str> = transforms
            .iter()
            .map(|t| t["child_frame_id"].as_str().expect("child"))
            .collect();
        assert_eq!(
            children[..8],
            ["link1", "link2", "link3", "link4", "link5", "link6", "link7", "flange"],
            "the Panda's seven links and its flange"
        );
        let flange: Isometry3<f64> = transforms[..8]
            .iter()
            .map(isometry)
            .fold(Isometry3::identity(), |a, b| a * b);
        let t = telemetry[log_time];
        let mut q = [0.0; MAX_DOF];
        for (qi, v) in q.iter_mut().zip(t["q_rad"].as_array().expect("q")) {
            *qi = v.as_f64().expect("rad");
        }
        let d = flange.inverse() * panda.f_m_e(&q);
        assert!(
            d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9,
            "world → flange = fMe of the recorded q {q:?}: off by {d}"
        );
    }
    let (_, scene) = msgs["/servod/scene"].last().expect("a scene");
    let bodies = scene["entities"]
        .as_array()
        .expect("entities")
        .iter()
        .filter(|e| e["id"].as_str().is_some_and(|id| id.starts_with("link")))
        .count();
    assert_eq!(
        bodies,
        panda.dof() + 1,
        "one body per link, the base's included"
    );
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_urdf_arm_recorded_without_its_model_gets_no_arm_rather_than_a_viper() {
    let path = temp_path("panda-unknown.mcap");
    record_panda(&path, RobotModels::default());
    let msgs = json_messages(&path);
    assert!(
        !msgs.contains_key("/servod/tf"),
        "no frames without the arm's model"
    );
    let scene = &msgs["/servod/scene"];
    assert!(
        scene.iter().all(|(_, s)| s["entities"]
            .as_array()
            .expect("entities")
            .iter()
            .all(|e| !e["id"].as_str().unwrap_or("").starts_with("link"))),
        "no link bodies drawn"
    );
    assert!(
        msgs.contains_key("/servod/camera/annotations"),
        "the Image panel still gets its points"
    );
    let _ = std::fs::remove_file(&path);
}
