//! Checks across the modules: every schema passes the viewer parser's
//! rules, every message has exactly its schema's fields, and the 3D
//! messages match the kinematics.

use crate::fixture::{limits, sensor, telemetry};
use crate::scene::{self, ArmMismatch, ConfiguredArm, FrameTransforms, RobotModels, SceneUpdate};
use crate::topics;
use crate::{all_specs, rules};
use kinematics::nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use kinematics::{Robot, UrdfRobot, Viper850, MAX_DOF};
use serde_json::Value;
use shm_types::{JointState, RobotCode};
use std::collections::{BTreeMap, BTreeSet};

#[test]
fn every_schema_passes_the_foxglove_parser_rules() {
    let specs = all_specs();
    assert!(specs.len() >= 14, "{} topics", specs.len());
    for spec in &specs {
        rules::check(&spec.schema)
            .unwrap_or_else(|e| panic!("{} ({}): {e}", spec.topic, spec.schema_name));
        assert_eq!(spec.schema["title"], spec.schema_name, "{}", spec.topic);
    }
    let topics: BTreeSet<&str> = specs.iter().map(|s| s.topic).collect();
    assert_eq!(topics.len(), specs.len(), "one schema per topic");
}

/// Every field of `message` is a property of `schema`, recursively, and
/// every required property is there.
fn conforms(message: &Value, schema: &Value, at: &str) {
    match message {
        Value::Object(o) => {
            let props = schema["properties"]
                .as_object()
                .unwrap_or_else(|| panic!("{at}: no properties"));
            for (k, v) in o {
                let p = props
                    .get(k)
                    .unwrap_or_else(|| panic!("{at}.{k}: not in the schema"));
                conforms(v, p, &format!("{at}.{k}"));
            }
            for r in schema["required"].as_array().into_iter().flatten() {
                let r = r.as_str().expect("names");
                assert!(o.contains_key(r), "{at}.{r}: required but absent");
            }
        }
        Value::Array(a) => {
            assert_eq!(schema["type"], "array", "{at}: array");
            for v in a {
                conforms(v, &schema["items"], &format!("{at}[]"));
            }
        }
        Value::Null => panic!("{at}: null"),
        Value::Number(n) => {
            if schema.get("oneOf").is_some() {
                return;
            }
            match schema["type"].as_str() {
                Some("number") => {}
                Some("integer") => assert!(n.is_i64() || n.is_u64(), "{at}: integer {n}"),
                t => panic!("{at}: number for type {t:?}"),
            }
        }
        Value::String(_) => assert_eq!(schema["type"], "string", "{at}"),
        Value::Bool(_) => assert_eq!(schema["type"], "boolean", "{at}"),
    }
}

#[test]
fn every_message_has_exactly_the_fields_of_its_schema() {
    let specs = all_specs();
    let schema_of = |topic: &str| {
        &specs
            .iter()
            .find(|s| s.topic == topic)
            .unwrap_or_else(|| panic!("{topic}"))
            .schema
    };
    let t = telemetry();
    let s = sensor();
    let robot = Viper850::default();
    let mut messages: Vec<(&str, Vec<u8>)> = topics::telemetry_messages(&t, Some(&limits())).into();
    messages.extend(topics::telemetry_messages(&t, None));
    let j = |v: &dyn erased::Ser| v.json();
    messages.push((
        topics::topic::JOINT_STATE,
        j(&topics::JointStateJson::new(
            &shm_types::JointState::default(),
        )),
    ));
    messages.push((topics::topic::SENSOR, j(&topics::SensorJson::new(&s))));
    messages.push((
        topics::topic::COMMAND,
        j(&topics::CommandJson::new(
            &shm_types::JointVelocityCommand::default(),
            6,
        )),
    ));
    messages.extend(scene::scene_messages(
        Some(&robot),
        &Viper850::e_m_c_default(),
        &t,
        Some(&s),
        1_700_000_000_123_456_789,
    ));
    let mut seen = BTreeSet::new();
    for (topic, bytes) in &messages {
        let v: Value = serde_json::from_slice(bytes).unwrap_or_else(|e| panic!("{topic}: {e}"));
        conforms(&v, schema_of(topic), topic);
        seen.insert(*topic);
    }
    assert_eq!(
        seen.len(),
        specs.len(),
        "a message for every topic: {seen:?}"
    );
    let e: Value = serde_json::from_slice(&messages[1].1).expect("json");
    assert!(e.get("error_px").is_none(), "NaN is an absent field: {e}");
}

mod erased {
    pub trait Ser {
        fn json(&self) -> Vec<u8>;
    }
    impl<T: serde::Serialize> Ser for T {
        fn json(&self) -> Vec<u8> {
            serde_json::to_vec(self).expect("serializes")
        }
    }
}

fn isometry(t: &scene::FrameTransform) -> Isometry3<f64> {
    let r = &t.rotation;
    Isometry3::from_parts(
        Translation3::new(t.translation.x, t.translation.y, t.translation.z),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

fn pose_of(p: &scene::PoseJson) -> Isometry3<f64> {
    let (t, r) = (&p.position, &p.orientation);
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

fn close(a: &Isometry3<f64>, b: &Isometry3<f64>) -> bool {
    let d = a.inverse() * b;
    d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9
}

/// The shipped Panda URDF, base `panda_link0`, flange `panda_link8`.
fn panda_urdf() -> UrdfRobot {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf");
    UrdfRobot::from_file(path, "panda_link0", "panda_link8").expect("the shipped Panda URDF")
}

/// A joint vector inside ±2 rad, different for every `k`.
fn joints(k: usize, dof: usize) -> [f64; MAX_DOF] {
    let mut q = [0.0; MAX_DOF];
    for (i, qi) in q.iter_mut().enumerate().take(dof) {
        *qi = ((k * 5 + i * 3) as f64 * 0.61).sin() * 2.0;
    }
    q
}

/// Walks `/servod/tf` from `world`: the world pose of every frame.
fn world_poses(tf: &FrameTransforms) -> BTreeMap<String, Isometry3<f64>> {
    let mut pose = Isometry3::identity();
    let mut frame = scene::WORLD.to_string();
    let mut at = BTreeMap::from([(frame.clone(), pose)]);
    for t in &tf.transforms {
        assert_eq!(
            t.parent_frame_id, frame,
            "a chain: each parent is the previous child"
        );
        pose *= isometry(t);
        frame = t.child_frame_id.clone();
        at.insert(frame.clone(), pose);
    }
    at
}

/// The transforms and the scene of `robot` match its kinematics at 20
/// poses: world → flange = fMe, world → camera = fMe eMc, the target's
/// points, and one link body per link whose cylinder, placed through the
/// transforms, runs from its frame's origin to the next frame's.
fn frames_and_bodies_match_the_kinematics(robot: &dyn Robot) {
    let e_m_c = Viper850::e_m_c_default();
    let s = sensor();
    for k in 0..20 {
        let q = joints(k, robot.dof());
        let tf = FrameTransforms::new(robot, &q, &e_m_c, Some(&s), 0);
        let at = world_poses(&tf);
        let frames = scene::link_frames(robot, &q);
        let name = robot.name();
        assert_eq!(
            tf.transforms.len(),
            robot.dof() + 3,
            "{name}: one transform per joint, flange, camera, target"
        );
        assert!(
            close(&at[scene::FLANGE], &robot.f_m_e(&q)),
            "{name}: world → flange = fMe at {q:?}"
        );
        assert!(
            close(&at[scene::CAMERA], &(robot.f_m_e(&q) * e_m_c)),
            "{name}: world → camera = fMe eMc"
        );
        let p = at[scene::TARGET] * Point3::from(s.o_p_points_m[0]);
        let expected = scene::target_point_in_world(robot, &q, &e_m_c, &s, 0);
        assert!(
            (p - expected).norm() < 1e-9,
            "{name}: target point 0 in the world"
        );
        let update = SceneUpdate::new(Some(robot), &q, Some(&s), 0);
        let bodies: Vec<_> = update
            .entities
            .iter()
            .filter(|e| e.id.starts_with("link"))
            .collect();
        assert_eq!(
            bodies.len(),
            robot.dof() + 1,
            "{name}: one body per link, the base's included"
        );
        for (i, body) in bodies.iter().enumerate() {
            assert_eq!(body.id, scene::link_entity_id(i), "{name}: body order");
            let frame = at
                .get(&body.frame_id)
                .unwrap_or_else(|| panic!("{name}: body {i} in unknown frame {}", body.frame_id));
            assert!(
                close(frame, &frames[i]),
                "{name}: body {i} sits in link frame {i}"
            );
            for c in &body.cylinders {
                let axis = pose_of(&c.pose);
                let half = Vector3::new(0.0, 0.0, c.size.z / 2.0);
                let (a, b) = (
                    frame * axis * Point3::from(-half),
                    frame * axis * Point3::from(half),
                );
                let (from, to) = (
                    frames[i].translation.vector,
                    frames[i + 1].translation.vector,
                );
                assert!(
                    (a.coords - from).norm() < 1e-9 && (b.coords - to).norm() < 1e-9,
                    "{name}: link {i} runs from frame {i} to frame {}",
                    i + 1
                );
            }
        }
    }
}

#[test]
fn the_viper_s_frames_and_link_bodies_match_its_kinematics() {
    frames_and_bodies_match_the_kinematics(&Viper850::default());
}

#[test]
fn the_panda_urdf_s_frames_and_link_bodies_match_its_kinematics() {
    let panda = panda_urdf();
    assert_eq!(panda.dof(), 7, "the Panda has 7 joints");
    frames_and_bodies_match_the_kinematics(&panda);
    let update = SceneUpdate::new(Some(&panda), &[0.0; MAX_DOF], None, 0);
    let with_cylinder = update
        .entities
        .iter()
        .filter(|e| !e.cylinders.is_empty())
        .count();
    assert!(
        (5..=8).contains(&with_cylinder),
        "links of length 0 (frames at one origin) get no cylinder, the others do: {with_cylinder}"
    );
}

fn joint_of(code: RobotCode, n_joints: u32) -> JointState {
    JointState {
        robot: code.code(),
        n_joints,
        ..JointState::default()
    }
}

fn panda_given() -> RobotModels {
    RobotModels::new(Some(ConfiguredArm {
        code: RobotCode::Urdf,
        robot: Box::new(panda_urdf()),
        label: "urdf:panda.urdf".into(),
    }))
}

#[test]
fn the_view_draws_the_robot_given_and_refuses_samples_of_another() {
    let given = panda_given();
    let robot = given
        .for_sample(Some(&joint_of(RobotCode::Urdf, 7)))
        .expect("the URDF Panda's own samples");
    assert_eq!(robot.dof(), 7, "the Panda, not the Viper");
    assert!(
        given.for_sample(None).is_ok(),
        "before the first joint sample: the robot given"
    );
    match given.for_sample(Some(&joint_of(RobotCode::ViperS850, 6))) {
        Err(ArmMismatch::Robot { reported, given }) => {
            assert_eq!(reported, "viper-s850", "what the plant says");
            assert_eq!(given, "urdf:panda.urdf", "what the view was given");
        }
        other => panic!("a Viper sample for a Panda view: {:?}", other.err()),
    }
    assert_eq!(
        given.for_sample(Some(&joint_of(RobotCode::Urdf, 6))).err(),
        Some(ArmMismatch::Joints {
            reported: 6,
            given: "urdf:panda.urdf".into(),
            dof: 7
        }),
        "a 6-joint URDF arm is not the 7-joint Panda"
    );
    let message = given
        .for_sample(Some(&joint_of(RobotCode::ViperS850, 6)))
        .err()
        .expect("mismatch")
        .to_string();
    assert!(
        message.contains("viper-s850") && message.contains("urdf:panda.urdf"),
        "the message names both robots: {message}"
    );
}

#[test]
fn without_a_robot_given_the_view_draws_built_in_models_and_no_urdf_arm() {
    let builtin = RobotModels::default();
    let viper = builtin
        .for_sample(Some(&joint_of(RobotCode::ViperS850, 6)))
        .expect("a Viper sample");
    assert_eq!(viper.name(), "viper850", "the built-in Viper");
    let panda = builtin
        .for_sample(Some(&joint_of(RobotCode::PandaDh, 7)))
        .expect("a Panda DH sample");
    assert_eq!(panda.dof(), 7, "the built-in Panda");
    assert_eq!(
        builtin
            .for_sample(Some(&joint_of(RobotCode::Urdf, 7)))
            .err(),
        Some(ArmMismatch::UrdfNotGiven),
        "a URDF arm is never drawn as a Viper"
    );
    assert_eq!(
        builtin.for_sample(None).err(),
        Some(ArmMismatch::NoJointSample),
        "no sample, no arm"
    );
    assert!(
        matches!(
            builtin.for_sample(Some(&joint_of(RobotCode::ViperS850, 7))),
            Err(ArmMismatch::Joints { .. })
        ),
        "a 7-joint Viper sample is refused"
    );
}

#[test]
fn without_an_arm_no_frames_are_sent_and_every_scene_clears_the_last() {
    let t = telemetry();
    let s = sensor();
    let topics_of = |robot: Option<&dyn Robot>| -> Vec<&str> {
        scene::scene_messages(robot, &Viper850::e_m_c_default(), &t, Some(&s), 5)
            .into_iter()
            .map(|(topic, _)| topic)
            .collect()
    };
    assert!(
        !topics_of(None).contains(&scene::topic::TF),
        "no arm: no transforms"
    );
    assert!(
        topics_of(Some(&Viper850::default())).contains(&scene::topic::TF),
        "an arm: transforms"
    );
    let update = SceneUpdate::new(None, &t.q, Some(&s), 7_000_000_000);
    assert!(
        update.entities.iter().all(|e| !e.id.starts_with("link")),
        "no arm drawn"
    );
    assert_eq!(update.deletions.len(), 1, "one deletion");
    assert_eq!(
        update.deletions[0].kind,
        scene::DELETE_ALL,
        "of all entities"
    );
    assert_eq!(
        update.deletions[0].timestamp, update.entities[0].timestamp,
        "older than this update's own entities"
    );
}

#[test]
fn joint_fractions_run_from_zero_at_the_lower_limit_to_one_at_the_upper() {
    let mut l = limits();
    l.n_joints = 2;
    l.q_min[1] = 0.0;
    assert_eq!(l.fraction(0, -2.0), Some(0.0), "lower limit");
    assert_eq!(l.fraction(0, 0.0), Some(0.5), "middle");
    assert_eq!(l.fraction(1, 2.0), Some(1.0), "upper limit");
    assert_eq!(l.fraction(2, 0.0), None, "joint beyond n_joints");
    assert_eq!(l.fraction(99, 0.0), None, "index beyond the arrays");
    assert_eq!(l.fraction(0, f64::NAN), None, "non-finite position");
    let r = topics::JointRange::new(&telemetry(), None);
    assert!(
        r.fraction.is_none(),
        "no fractions until the limits are known"
    );
    let r = topics::JointRange::new(&telemetry(), Some(&limits()));
    assert_eq!(r.fraction.expect("known")[1], 0.75, "q = 1 in [-2, 2]");
}

#[test]
fn the_camera_annotations_draw_current_and_desired_points() {
    let a = scene::ImageAnnotations::new(&telemetry(), 5);
    assert_eq!(a.points[0].points[1].x, 3.0, "current point 2, u");
    assert_eq!(a.points[1].points[0].y, 6.0, "desired point 1, v");
    assert_eq!(a.points[2].points.len(), 4, "one error segment per point");
    let c = scene::CameraCalibration::new(&sensor().camera, 5);
    assert_eq!((c.width, c.height), (640, 480), "image size");
    assert_eq!(c.k[2], 320.0, "u0 in K");
}
