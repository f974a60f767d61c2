//! Forward kinematics and Jacobians of every model, against hand values and
//! finite differences of the forward kinematics.

mod common;

use common::{fd_twist, max_abs, random_q, rng};
use kinematics::nalgebra::{Matrix3, Vector3};
use kinematics::{
    by_name, camera_jacobian, f_m_c, Cartesian2d, Gantry6, JointKind, Robot, Viper850, MAX_DOF,
    ROBOT_NAMES,
};
use std::f64::consts::PI;

const CONFIGS: usize = 250;
const H: f64 = 1e-6;
const TOL: f64 = 1e-7;

fn deg(x: f64) -> f64 {
    x * PI / 180.0
}

fn with_joint(q: &[f64; MAX_DOF], i: usize, s: f64) -> [f64; MAX_DOF] {
    let mut q2 = *q;
    q2[i] += s;
    q2
}

/// Checks fJe and eJe column by column against finite differences of fMe at
/// `CONFIGS` random configurations within the limits.
fn assert_jacobians_match_finite_differences(robot: &dyn Robot, seed: u64) {
    let mut rng = rng(seed);
    for k in 0..CONFIGS {
        let q = random_q(robot, &mut rng);
        let f_j_e = robot.f_j_e(&q);
        let e_j_e = robot.e_j_e(&q);
        for i in 0..MAX_DOF {
            if i >= robot.dof() {
                assert_eq!(
                    f_j_e.column(i).norm(),
                    0.0,
                    "{}: fJe column {i} beyond dof must be zero",
                    robot.name()
                );
                assert_eq!(
                    e_j_e.column(i).norm(),
                    0.0,
                    "{}: eJe column {i} beyond dof must be zero",
                    robot.name()
                );
                continue;
            }
            let path = |s: f64| robot.f_m_e(&with_joint(&q, i, s));
            let spatial = fd_twist(path, H, false);
            let body = fd_twist(path, H, true);
            let err_f = (f_j_e.column(i) - spatial).abs().max();
            let err_e = (e_j_e.column(i) - body).abs().max();
            assert!(
                err_f < TOL,
                "{}: fJe column {i} differs from finite differences by {err_f:e} at config #{k} q = {q:?}\nfJe col = {}\nfd = {}",
                robot.name(),
                f_j_e.column(i).transpose(),
                spatial.transpose()
            );
            assert!(
                err_e < TOL,
                "{}: eJe column {i} differs from finite differences by {err_e:e} at config #{k} q = {q:?}",
                robot.name()
            );
        }
    }
}

#[test]
fn viper_flange_at_zero_has_identity_rotation_at_0_35_0_0_9216() {
    let f_m_e = Viper850::default().f_m_e(&[0.0; MAX_DOF]);
    let r = f_m_e.rotation.to_rotation_matrix().into_inner();
    let t = f_m_e.translation.vector;
    assert!(
        max_abs(&(r - Matrix3::identity())) < 1e-12,
        "fRe(0) must be the identity, got {r}"
    );
    assert!(
        (t - Vector3::new(0.35, 0.0, 0.9216)).abs().max() < 1e-12,
        "f_t_e(0) must be (0.35, 0, 0.9216), got {t}"
    );
}

#[test]
fn viper_q2_at_minus_90_degrees_turns_the_whole_arm_a_quarter_turn_about_joint_2() {
    // At q = 0 the upper arm (a2) is horizontal along x and the forearm (d4,
    // d6) vertical; joint 2 turns about the base y through (a1, 0, d1).
    // q2 = −90° raises the upper arm and lays the forearm along −x.
    let mut q = [0.0; MAX_DOF];
    q[1] = -PI / 2.0;
    let m = Viper850::default().f_m_e(&q);
    let expected = Vector3::new(0.075 - 0.405 - 0.1816, 0.0, 0.335 + 0.365 - 0.090);
    let t = m.translation.vector;
    assert!(
        (t - expected).abs().max() < 1e-12,
        "flange at q2 = −90° must be at {expected}, got {t}"
    );
    let z_e = m.rotation * Vector3::z();
    assert!(
        (z_e + Vector3::x()).norm() < 1e-12,
        "flange axis at q2 = −90° must be −x, got {z_e}"
    );
}

#[test]
fn viper_default_limits_are_visp_software_limits_in_radians() {
    let viper = Viper850::default();
    let q_min = [-170.0, -190.0, -29.0, -190.0, -120.0, -360.0].map(deg);
    let q_max = [170.0, 45.0, 256.0, 190.0, 120.0, 360.0].map(deg);
    for i in 0..6 {
        assert!(
            (viper.q_min()[i] - q_min[i]).abs() < 1e-15,
            "q_min[{i}] must be {} rad",
            q_min[i]
        );
        assert!(
            (viper.q_max()[i] - q_max[i]).abs() < 1e-15,
            "q_max[{i}] must be {} rad",
            q_max[i]
        );
        assert!(viper.dq_max()[i] > 0.0, "dq_max[{i}] must be positive");
        assert_eq!(
            viper.joint_kind(i),
            JointKind::Revolute,
            "every Viper joint is revolute"
        );
    }
}

#[test]
fn viper_default_camera_transform_is_the_flea2_calibration() {
    let e_m_c = Viper850::e_m_c_default();
    let t = e_m_c.translation.vector;
    assert!(
        (t - Vector3::new(-0.0456, -0.0013, 0.001)).abs().max() < 1e-15,
        "eMc translation, got {t}"
    );
    let angles = kinematics::twist::rxyz_angles(&e_m_c.rotation.to_rotation_matrix());
    let expected = [0.15, 1.28, -90.8].map(deg);
    for k in 0..3 {
        assert!(
            (angles[k] - expected[k]).abs() < 1e-12,
            "eMc Rxyz angle {k} must be {}, got {}",
            expected[k],
            angles[k]
        );
    }
}

#[test]
fn viper_jacobians_match_finite_differences_at_random_configurations() {
    assert_jacobians_match_finite_differences(&Viper850::default(), 1);
}

#[test]
fn gantry_jacobians_match_finite_differences_at_random_configurations() {
    assert_jacobians_match_finite_differences(&Gantry6::default(), 2);
}

#[test]
fn cartesian2d_jacobians_match_finite_differences_at_random_configurations() {
    assert_jacobians_match_finite_differences(&Cartesian2d::default(), 3);
}

#[test]
fn gantry_default_limits_are_marchand_1996_tables_in_si() {
    let g = Gantry6::default();
    let q_min = [-0.740, -0.750, -0.496, deg(-171.0), deg(-5.0), deg(-90.0)];
    let q_max = [0.750, 0.640, 0.500, deg(162.0), deg(141.0), deg(90.0)];
    for i in 0..6 {
        assert!(
            (g.q_min()[i] - q_min[i]).abs() < 1e-15,
            "gantry q_min[{i}] must be {}",
            q_min[i]
        );
        assert!(
            (g.q_max()[i] - q_max[i]).abs() < 1e-15,
            "gantry q_max[{i}] must be {}",
            q_max[i]
        );
        let kind = if i < 3 {
            JointKind::Prismatic
        } else {
            JointKind::Revolute
        };
        assert_eq!(g.joint_kind(i), kind, "gantry joint {i} kind");
    }
}

#[test]
fn gantry_forward_kinematics_matches_visp_afma6_at_hand_configurations() {
    let g = Gantry6::default();
    // q = 0: vpAfma6's fMe rows (0 1 0), (0 0 1), (1 0 0), origin 0.
    let m0 = g.f_m_e(&[0.0; MAX_DOF]);
    let r0 = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0);
    assert!(
        max_abs(&(m0.rotation.to_rotation_matrix().into_inner() - r0)) < 1e-15,
        "fRe(0) must be vpAfma6's"
    );
    // Translations move the origin one for one; q4 = 90° turns the tool axis
    // from base y to −x.
    let q = [0.1, -0.2, 0.3, PI / 2.0, 0.0, 0.0, 0.0];
    let m = g.f_m_e(&q);
    assert!(
        (m.translation.vector - Vector3::new(0.1, -0.2, 0.3)).norm() < 1e-15,
        "gantry origin must be (q1, q2, q3)"
    );
    let z_e = m.rotation * Vector3::z();
    assert!(
        (z_e - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12,
        "tool axis at q4 = 90° must be −x, got {z_e}"
    );
    // q5 = 90° raises the tool axis to the base z.
    let q = [0.0, 0.0, 0.0, 0.3, PI / 2.0, -0.4, 0.0];
    let z_e = g.f_m_e(&q).rotation * Vector3::z();
    assert!(
        (z_e - Vector3::z()).norm() < 1e-12,
        "tool axis at q5 = 90° must be +z, got {z_e}"
    );
}

#[test]
fn gantry_wrist_is_singular_at_q5_90_degrees_and_only_there() {
    let g = Gantry6::default();
    let mut rng = rng(4);
    for _ in 0..CONFIGS {
        let q = random_q(&g, &mut rng);
        let det = g.f_j_e(&q).fixed_view::<6, 6>(0, 0).determinant();
        assert!(
            (det - q[4].cos()).abs() < 1e-12,
            "det fJe must be cos q5 = {}, got {det}",
            q[4].cos()
        );
    }
    let q = [0.1, 0.2, -0.1, 0.7, PI / 2.0, 0.3, 0.0];
    let j = g.f_j_e(&q);
    assert!(
        j.fixed_view::<6, 6>(0, 0).determinant().abs() < 1e-15,
        "fJe must be singular at q5 = 90°"
    );
    let axis4 = j.fixed_view::<3, 1>(3, 3).into_owned();
    let axis6 = j.fixed_view::<3, 1>(3, 5).into_owned();
    assert!(
        axis4.cross(&axis6).norm() < 1e-15,
        "joint 4 and joint 6 axes must align at q5 = 90°"
    );
}

#[test]
fn cartesian2d_moves_the_point_in_the_plane_and_ignores_extra_joints() {
    let c = Cartesian2d::default();
    let q = [1.5, -4.0, 7.0, 8.0, 9.0, 10.0, 11.0];
    let m = c.f_m_e(&q);
    assert!(
        (m.translation.vector - Vector3::new(1.5, -4.0, 0.0)).norm() < 1e-15,
        "origin must be (q1, q2, 0)"
    );
    assert!(m.rotation.angle() < 1e-15, "the 2-D robot never rotates");
    assert_eq!(c.dof(), 2, "two joints");
    assert!(
        c.q_min()[0] <= -10.0 && c.q_max()[1] >= 10.0,
        "default limits cover the paper's ±4 m example"
    );
    assert_eq!(c.q_min()[2..], [0.0; 5], "limits beyond dof are zero");
    assert_eq!(c.dq_max()[2..], [0.0; 5], "speeds beyond dof are zero");
}

#[test]
fn camera_jacobian_maps_joint_rates_to_the_camera_twist_in_the_camera_frame() {
    let mut rng = rng(5);
    for robot in [&Viper850::default() as &dyn Robot, &Gantry6::default()] {
        let e_m_c = if robot.name() == "viper850" {
            Viper850::e_m_c_default()
        } else {
            common::random_pose(&mut rng, 0.1, 1.0)
        };
        for _ in 0..50 {
            let q = random_q(robot, &mut rng);
            let c_j_e = camera_jacobian(robot, &q, &e_m_c);
            for i in 0..robot.dof() {
                let body = fd_twist(|s| f_m_c(robot, &with_joint(&q, i, s), &e_m_c), H, true);
                let err = (c_j_e.column(i) - body).abs().max();
                assert!(
                    err < TOL,
                    "{}: cJe column {i} differs from finite differences by {err:e}",
                    robot.name()
                );
            }
        }
    }
}

#[test]
fn every_model_has_zero_limits_and_speeds_beyond_its_joints() {
    for name in ROBOT_NAMES {
        let robot = by_name(name).expect("documented model");
        for i in robot.dof()..MAX_DOF {
            assert_eq!(robot.q_min()[i], 0.0, "{name}: q_min[{i}] beyond dof");
            assert_eq!(robot.q_max()[i], 0.0, "{name}: q_max[{i}] beyond dof");
            assert_eq!(robot.dq_max()[i], 0.0, "{name}: dq_max[{i}] beyond dof");
        }
    }
}

#[test]
fn by_name_finds_every_documented_model_and_nothing_else() {
    for name in ROBOT_NAMES {
        let robot = by_name(name).unwrap_or_else(|| panic!("{name} must be known"));
        assert_eq!(robot.name(), name, "by_name({name}) must return that model");
    }
    assert!(by_name("puma560").is_none(), "unknown names give None");
    assert!(by_name("").is_none(), "the empty name gives None");
}
