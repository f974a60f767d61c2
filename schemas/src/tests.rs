//! Checks across the modules: every schema passes the viewer parser's
//! rules, every message has exactly its schema's fields, and the 3D
//! messages match the kinematics.

use crate::scene::{self, FrameTransforms, SceneUpdate};
use crate::topics::{self, JointLimits};
use crate::{all_specs, rules};
use kinematics::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use kinematics::{Robot, Viper850};
use serde_json::Value;
use shm_types::{FixedText, SensorSample, Telemetry, MAX_JOINTS};
use std::collections::BTreeSet;

fn telemetry() -> Telemetry {
    let mut t = Telemetry {
        tick: 42,
        stamp_ns: 1_000_000,
        scheme: FixedText::new("fusion"),
        n_points: 2,
        n_weights: 3,
        lambda: 0.8,
        compute_ns: 12_000,
        error_px: f64::NAN,
        ..Telemetry::default()
    };
    t.points_px[0] = [1.0, 2.0];
    t.points_px[1] = [3.0, 4.0];
    t.desired_px[0] = [5.0, 6.0];
    t.desired_px[1] = [7.0, 8.0];
    t.weights[..3].copy_from_slice(&[0.0, 0.5, 1.0]);
    t.q[1] = 1.0;
    t.q[2] = -1.0;
    t
}

fn limits() -> JointLimits {
    JointLimits {
        n_joints: MAX_JOINTS,
        q_min: [-2.0; MAX_JOINTS],
        q_max: [2.0; MAX_JOINTS],
    }
}

fn sensor() -> SensorSample {
    let mut s = SensorSample {
        n_points: 2,
        c_t_o_m: [0.01, -0.02, 0.5],
        c_thetau_o_rad: [0.1, 0.0, -0.2],
        ..SensorSample::default()
    };
    s.camera.px = 800.0;
    s.camera.py = 800.0;
    s.camera.u0 = 320.0;
    s.camera.v0 = 240.0;
    s.camera.width_px = 640.0;
    s.camera.height_px = 480.0;
    s.o_p_points_m[0] = [0.05, 0.05, 0.0];
    s.o_p_points_m[1] = [-0.05, 0.05, 0.0];
    s.points[0].visible = 1;
    s.occluder.present = 1;
    s.occluder.centre.z_m = 0.3;
    s.occluder.radius_m = 0.02;
    s
}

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
        &robot,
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

#[test]
fn the_frame_chain_to_the_flange_equals_f_m_e_and_the_camera_f_m_e_e_m_c() {
    let robot = Viper850::default();
    let e_m_c = Viper850::e_m_c_default();
    for k in 0..20 {
        let mut q = [0.0; kinematics::MAX_DOF];
        for (i, qi) in q.iter_mut().enumerate().take(6) {
            *qi = ((k * 5 + i * 3) as f64 * 0.61).sin() * 2.0;
        }
        let s = sensor();
        let tf = FrameTransforms::new(&robot, &q, &e_m_c, Some(&s), 0);
        let mut pose = Isometry3::identity();
        let mut frame = scene::WORLD.to_string();
        let mut at = std::collections::BTreeMap::new();
        for t in &tf.transforms {
            assert_eq!(
                t.parent_frame_id, frame,
                "a chain: each parent is the previous child"
            );
            pose *= isometry(t);
            frame = t.child_frame_id.clone();
            at.insert(frame.clone(), pose);
        }
        assert_eq!(tf.transforms.len(), 9, "6 links, flange, camera, target");
        let close = |a: &Isometry3<f64>, b: &Isometry3<f64>| {
            let d = a.inverse() * b;
            d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9
        };
        assert!(
            close(&at[scene::FLANGE], &robot.f_m_e(&q)),
            "world → flange = fMe at {q:?}"
        );
        assert!(
            close(&at[scene::CAMERA], &(robot.f_m_e(&q) * e_m_c)),
            "world → camera = fMe eMc"
        );
        let p = at[scene::TARGET] * kinematics::nalgebra::Point3::from(s.o_p_points_m[0]);
        let expected = scene::target_point_in_world(&robot, &q, &e_m_c, &s, 0);
        assert!((p - expected).norm() < 1e-9, "target point 0 in the world");
        // The arm drawn through the same frames' origins.
        let scene = SceneUpdate::new(&robot, &q, Some(&s), 0);
        let arm = &scene.entities[0];
        assert_eq!(arm.frame_id, scene::WORLD, "arm in the world frame");
        let last = arm.lines[0].points.last().expect("points");
        let f = robot.f_m_e(&q).translation.vector;
        assert!(
            (Vector3::new(last.x, last.y, last.z) - f).norm() < 1e-9,
            "the line ends at the flange"
        );
    }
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
