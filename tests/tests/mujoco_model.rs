//! servod's model of the Panda (the URDF chain `robots/panda/panda.urdf`,
//! panda_link0 → panda_link8, and the camera mount of
//! `plants/mujoco/servod-panda.toml`) and the MuJoCo plant's model
//! (`plants/mujoco/panda/panda.xml`) are the same arm: the same joints and
//! limits, and the same flange and camera poses at 25 seeded random
//! configurations within the limits (`plants/mujoco/flange_poses.py`), to
//! 1e-6. Both files are read at test time, so changing either fails here.

use kinematics::nalgebra::{Isometry3, Matrix4};
use kinematics::{Robot, UrdfRobot, MAX_DOF};
use serde_json::Value;
use tests::python;

/// Configurations compared (the issue asks for at least 20).
const CONFIGURATIONS: usize = 25;
/// Largest allowed difference of any entry of the 4×4 poses (m, or unitless
/// for the rotation part) and of any limit.
const TOLERANCE: f64 = 1e-6;

fn urdf_panda() -> UrdfRobot {
    let path = python::workspace_root().join("robots/panda/panda.urdf");
    UrdfRobot::from_file(&path, "panda_link0", "panda_link8")
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// eMc exactly as servod resolves it from the configuration the plant reads.
fn servod_e_m_c() -> Isometry3<f64> {
    let path = python::workspace_root().join("plants/mujoco/servod-panda.toml");
    let cfg = daemon::config::load(&path)
        .unwrap_or_else(|e| panic!("{}: {e:?}", path.display()))
        .resolve()
        .unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
    cfg.task.e_m_c
}

/// flange_poses.py's report on the MuJoCo model.
fn mujoco_report() -> Value {
    let text = python::run_script(
        "plants/mujoco/flange_poses.py",
        &[&CONFIGURATIONS.to_string()],
    );
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("flange_poses.py printed no JSON ({e})"))
}

fn floats(v: &Value, what: &str) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what} is an array: {v}"))
        .iter()
        .map(|x| {
            x.as_f64()
                .unwrap_or_else(|| panic!("{what}: number, not {x}"))
        })
        .collect()
}

fn matrix(v: &Value, what: &str) -> Matrix4<f64> {
    let rows = v
        .as_array()
        .unwrap_or_else(|| panic!("{what} is a 4×4 array"));
    assert_eq!(rows.len(), 4, "{what} has 4 rows");
    let mut m = Matrix4::zeros();
    for (i, row) in rows.iter().enumerate() {
        let r = floats(row, what);
        assert_eq!(r.len(), 4, "{what} row {i} has 4 entries");
        for (j, x) in r.into_iter().enumerate() {
            m[(i, j)] = x;
        }
    }
    m
}

fn largest_difference(a: &Matrix4<f64>, b: &Matrix4<f64>) -> f64 {
    (a - b).abs().max()
}

#[test]
fn the_urdf_chain_and_the_mujoco_model_have_the_same_joints_and_limits() {
    let urdf = urdf_panda();
    let report = mujoco_report();
    let joints = &report["joints"];
    let names: Vec<&str> = joints["names"]
        .as_array()
        .expect("joint names")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(urdf.dof(), 7, "the Panda chain has 7 joints");
    assert_eq!(
        names,
        urdf.joint_names(),
        "MuJoCo's joints are the URDF chain's, in order"
    );
    let n = urdf.dof();
    for (key, ours) in [
        ("q_min", urdf.q_min()),
        ("q_max", urdf.q_max()),
        ("dq_max", urdf.dq_max()),
    ] {
        let theirs = floats(&joints[key], key);
        assert_eq!(theirs.len(), n, "{key}: one value per joint");
        for i in 0..n {
            assert!(
                (theirs[i] - ours[i]).abs() <= TOLERANCE,
                "{key}[{i}]: MuJoCo {} vs URDF {}",
                theirs[i],
                ours[i]
            );
        }
    }
}

#[test]
fn the_urdf_chain_and_the_mujoco_model_agree_on_flange_and_camera_poses_to_1e_6() {
    let urdf = urdf_panda();
    let e_m_c = servod_e_m_c();
    let report = mujoco_report();
    let poses = report["poses"].as_array().expect("poses");
    assert_eq!(
        poses.len(),
        CONFIGURATIONS,
        "one pose per requested configuration"
    );
    let (q_min, q_max) = (urdf.q_min(), urdf.q_max());
    let mut worst = (0.0_f64, 0.0_f64);
    let mut seen_min = [f64::INFINITY; MAX_DOF];
    let mut seen_max = [f64::NEG_INFINITY; MAX_DOF];
    for (k, p) in poses.iter().enumerate() {
        let q_json = floats(&p["q"], "q");
        assert_eq!(q_json.len(), urdf.dof(), "configuration {k}: 7 joints");
        let mut q = [0.0; MAX_DOF];
        q[..q_json.len()].copy_from_slice(&q_json);
        for i in 0..urdf.dof() {
            assert!(
                (q_min[i]..=q_max[i]).contains(&q[i]),
                "configuration {k}: q[{i}] = {} within the URDF limits",
                q[i]
            );
            seen_min[i] = seen_min[i].min(q[i]);
            seen_max[i] = seen_max[i].max(q[i]);
        }
        let f_m_e = urdf.f_m_e(&q);
        let d_e = largest_difference(&f_m_e.to_homogeneous(), &matrix(&p["f_m_e"], "f_m_e"));
        let f_m_c = kinematics::robot::f_m_c(&urdf, &q, &e_m_c);
        let d_c = largest_difference(&f_m_c.to_homogeneous(), &matrix(&p["f_m_c"], "f_m_c"));
        assert!(
            d_e <= TOLERANCE,
            "configuration {k} (q = {q_json:?}): flange poses differ by {d_e:e} \
             (URDF fMe {f_m_e}, MuJoCo {})",
            p["f_m_e"]
        );
        assert!(
            d_c <= TOLERANCE,
            "configuration {k} (q = {q_json:?}): camera poses differ by {d_c:e} \
             (URDF fMe·eMc {f_m_c}, MuJoCo {})",
            p["f_m_c"]
        );
        worst = (worst.0.max(d_e), worst.1.max(d_c));
    }
    for i in 0..urdf.dof() {
        assert!(
            seen_max[i] - seen_min[i] > 0.5 * (q_max[i] - q_min[i]),
            "joint {i}: the configurations cover half its range or more \
             (seen {}..{}), not one pose",
            seen_min[i],
            seen_max[i]
        );
    }
    eprintln!(
        "urdf vs mujoco: {CONFIGURATIONS} configurations, largest difference fMe {:e}, fMc {:e}",
        worst.0, worst.1
    );
}
