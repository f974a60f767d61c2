//! The shipped URDF arms against independent references: Pinocchio's
//! kinematics of the UR5, the Panda and the Viper URDF (fixtures written by
//! kinematics/fixtures/generate.py), the built-in Viper s850 for the Viper
//! URDF written from its DH table, and finite differences of fMe.

mod common;

use common::{fd_twist, random_q, rng};
use kinematics::nalgebra::{DMatrix, Isometry3};
use kinematics::{Robot, UrdfRobot, Viper850, MAX_DOF};
use serde::Deserialize;

/// Pinocchio agreement required by issue 15.
const PINOCCHIO_TOL: f64 = 1e-9;
/// Built-in Viper agreement required by issue 15.
const VIPER_TOL: f64 = 1e-12;

#[derive(Deserialize)]
struct Fixture {
    urdf: String,
    base: String,
    tip: String,
    joints: Vec<String>,
    configurations: Vec<Configuration>,
}

#[derive(Deserialize)]
struct Configuration {
    q: Vec<f64>,
    f_m_e: Vec<Vec<f64>>,
    f_j_e: Vec<Vec<f64>>,
    e_j_e: Vec<Vec<f64>>,
}

fn repo_path(relative: &str) -> String {
    format!("{}/../{relative}", env!("CARGO_MANIFEST_DIR"))
}

fn load(urdf: &str, base: &str, tip: &str) -> UrdfRobot {
    UrdfRobot::from_file(repo_path(urdf), base, tip)
        .unwrap_or_else(|e| panic!("{urdf} {base} → {tip} must load: {e}"))
}

fn matrix(rows: &[Vec<f64>]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), rows[0].len(), |r, c| rows[r][c])
}

fn joint_vector(q: &[f64]) -> [f64; MAX_DOF] {
    let mut out = [0.0; MAX_DOF];
    out[..q.len()].copy_from_slice(q);
    out
}

/// Largest |a − b| over the first `cols` columns of a 6-row Jacobian.
fn jacobian_deviation<J>(servod: &J, reference: &DMatrix<f64>) -> f64
where
    J: std::ops::Index<(usize, usize), Output = f64>,
{
    let mut max = 0.0_f64;
    for r in 0..6 {
        for c in 0..reference.ncols() {
            max = max.max((servod[(r, c)] - reference[(r, c)]).abs());
        }
    }
    max
}

/// Checks one fixture and returns the largest deviations (fMe, fJe, eJe).
fn compare_with_pinocchio(fixture: &str) -> [f64; 3] {
    let path = repo_path(&format!("kinematics/fixtures/{fixture}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let fx: Fixture = serde_json::from_str(&text).expect("fixture JSON");
    let robot = load(&fx.urdf, &fx.base, &fx.tip);
    assert_eq!(
        robot.joint_names(),
        fx.joints,
        "{fixture}: same joints as Pinocchio, same order"
    );
    assert!(
        fx.configurations.len() >= 20,
        "{fixture}: at least 20 configurations"
    );
    let mut worst = [0.0_f64; 3];
    for (k, c) in fx.configurations.iter().enumerate() {
        let q = joint_vector(&c.q);
        let f_m_e = robot.f_m_e(&q).to_homogeneous();
        let dev = [
            (DMatrix::from_column_slice(4, 4, f_m_e.as_slice()) - matrix(&c.f_m_e))
                .abs()
                .max(),
            jacobian_deviation(&robot.f_j_e(&q), &matrix(&c.f_j_e)),
            jacobian_deviation(&robot.e_j_e(&q), &matrix(&c.e_j_e)),
        ];
        for (what, d) in ["fMe", "fJe", "eJe"].iter().zip(dev) {
            assert!(
                d < PINOCCHIO_TOL,
                "{fixture} configuration #{k} q = {:?}: {what} differs from Pinocchio's by {d:e}",
                c.q
            );
        }
        for (w, d) in worst.iter_mut().zip(dev) {
            *w = w.max(d);
        }
    }
    println!(
        "{fixture}: {} configurations, max |servod − Pinocchio|: fMe {:.1e}, fJe {:.1e}, eJe {:.1e}",
        fx.configurations.len(),
        worst[0],
        worst[1],
        worst[2]
    );
    worst
}

#[test]
fn ur5_base_link_to_tool0_matches_pinocchio() {
    compare_with_pinocchio("ur5_tool0");
}

#[test]
fn panda_link0_to_link8_matches_pinocchio() {
    compare_with_pinocchio("panda_link8");
}

#[test]
fn panda_link0_to_hand_tcp_matches_pinocchio() {
    compare_with_pinocchio("panda_hand_tcp");
}

#[test]
fn viper_urdf_matches_pinocchio() {
    compare_with_pinocchio("viper850_flange");
}

#[test]
fn shipped_arms_have_the_file_limits_and_joint_counts() {
    let panda = load("robots/panda/panda.urdf", "panda_link0", "panda_link8");
    assert_eq!(panda.dof(), 7, "the Panda has seven joints");
    assert_eq!(panda.q_min()[3], -3.0718, "Panda joint 4 lower limit");
    assert_eq!(panda.q_max()[3], -0.0698, "Panda joint 4 upper limit");
    assert_eq!(panda.dq_max()[6], 2.61, "Panda joint 7 velocity limit");
    let ur5 = load("robots/ur5/ur5.urdf", "base_link", "tool0");
    assert_eq!(ur5.dof(), 6, "the UR5 has six joints");
    // The file's rounded π, not PI: what the URDF says is what servod uses.
    assert_eq!(
        ur5.q_max()[2],
        "3.14159265359".parse::<f64>().unwrap(),
        "UR5 elbow upper limit"
    );
    assert_eq!(ur5.dq_max()[0], 3.15, "UR5 shoulder pan velocity limit");
}

/// fJe and eJe column by column against central differences of fMe.
fn assert_jacobians_match_finite_differences(robot: &UrdfRobot, seed: u64) {
    const H: f64 = 1e-6;
    let mut rng = rng(seed);
    for k in 0..50 {
        let q = random_q(robot, &mut rng);
        let (f_j_e, e_j_e) = (robot.f_j_e(&q), robot.e_j_e(&q));
        for i in 0..robot.dof() {
            let path = |s: f64| {
                let mut qs = q;
                qs[i] += s;
                robot.f_m_e(&qs)
            };
            let err_f = (f_j_e.column(i) - fd_twist(path, H, false)).abs().max();
            let err_e = (e_j_e.column(i) - fd_twist(path, H, true)).abs().max();
            assert!(
                err_f < 1e-7 && err_e < 1e-7,
                "{}: column {i} at #{k} differs from finite differences: fJe {err_f:e}, eJe {err_e:e}",
                robot.robot_name()
            );
        }
    }
}

#[test]
fn shipped_arm_jacobians_match_finite_differences() {
    assert_jacobians_match_finite_differences(
        &load("robots/panda/panda.urdf", "panda_link0", "panda_hand_tcp"),
        21,
    );
    assert_jacobians_match_finite_differences(
        &load("robots/ur5/ur5.urdf", "base_link", "tool0"),
        22,
    );
}

fn viper_urdf() -> UrdfRobot {
    load("robots/viper850/viper850.urdf", "base_link", "flange")
}

fn pose_deviation(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.to_homogeneous() - b.to_homogeneous()).abs().max()
}

#[test]
fn viper_urdf_from_dh_gives_the_builtin_fme_and_jacobians() {
    let (urdf, builtin) = (viper_urdf(), Viper850::default());
    let mut rng = rng(850);
    let mut worst = [0.0_f64; 3];
    for k in 0..50 {
        let q = if k == 0 {
            [0.0; MAX_DOF]
        } else {
            random_q(&builtin, &mut rng)
        };
        let dev = [
            pose_deviation(&urdf.f_m_e(&q), &builtin.f_m_e(&q)),
            (urdf.e_j_e(&q) - builtin.e_j_e(&q)).abs().max(),
            (urdf.f_j_e(&q) - builtin.f_j_e(&q)).abs().max(),
        ];
        for (what, d) in ["fMe", "eJe", "fJe"].iter().zip(dev) {
            assert!(
                d < VIPER_TOL,
                "configuration #{k} q = {q:?}: {what} differs by {d:e}"
            );
        }
        for (w, d) in worst.iter_mut().zip(dev) {
            *w = w.max(d);
        }
    }
    println!(
        "viper850.urdf vs built-in, 50 configurations: max fMe {:.1e}, eJe {:.1e}, fJe {:.1e}",
        worst[0], worst[1], worst[2]
    );
}

#[test]
fn viper_urdf_has_the_builtin_limits_and_camera_mount() {
    let (urdf, builtin) = (viper_urdf(), Viper850::default());
    for i in 0..6 {
        assert!(
            (urdf.q_min()[i] - builtin.q_min()[i]).abs() < 1e-15
                && (urdf.q_max()[i] - builtin.q_max()[i]).abs() < 1e-15
                && urdf.dq_max()[i] == builtin.dq_max()[i],
            "joint {i}: URDF limits must be the built-in ones"
        );
    }
    let e_m_c = urdf
        .e_m_link("camera")
        .expect("the camera link is fixed to the flange");
    let d = pose_deviation(&e_m_c, &Viper850::e_m_c_default());
    assert!(
        d < VIPER_TOL,
        "eMc of the camera link differs from the built-in by {d:e}"
    );
}

#[test]
fn link_frames_of_a_urdf_arm_end_at_fme_and_carry_the_jacobian_axes() {
    use kinematics::MAX_LINK_FRAMES;
    let panda = load("robots/panda/panda.urdf", "panda_link0", "panda_link8");
    let mut rng = rng(3);
    for k in 0..25 {
        let q = random_q(&panda, &mut rng);
        let mut frames = [Isometry3::identity(); MAX_LINK_FRAMES];
        let n = panda.link_frames(&q, &mut frames);
        assert_eq!(n, panda.dof() + 2, "base, one frame per joint, tip");
        assert!(
            pose_deviation(&frames[n - 1], &panda.f_m_e(&q)) < 1e-9,
            "the last frame is fMe at #{k}"
        );
        // A revolute joint turns its child link about an axis through its
        // origin: the angular column i of fJe is that link's axis, and the
        // linear one is ω × (p_e − p_link).
        let f_j_e = panda.f_j_e(&q);
        let p_e = frames[n - 1].translation.vector;
        for i in 0..panda.dof() {
            let w = f_j_e.fixed_view::<3, 1>(3, i).into_owned();
            let v = f_j_e.fixed_view::<3, 1>(0, i).into_owned();
            let p_i = frames[i + 1].translation.vector;
            assert!(
                (v - w.cross(&(p_e - p_i))).norm() < 1e-9,
                "link frame {} lies on joint {}'s axis at #{k}",
                i + 1,
                i + 1
            );
        }
    }
}
