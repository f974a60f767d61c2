//! Interaction matrices against finite differences of the features when the
//! camera moves by a small twist (ṡ = L v_c, v_c in the camera frame).

mod common;

use common::{random_point_in_front, random_pose, random_twist, rng};
use kinematics::interaction::{pbvs, pbvs_feature, point_uv, point_xy};
use kinematics::nalgebra::{Isometry3, Matrix3, SMatrix, Vector6};
use kinematics::twist::{exp_map, from_thetau};
use kinematics::Camera;
use std::f64::consts::PI;

const DT: f64 = 1e-6;

/// Pose of a static object in the camera after the camera moved with twist v
/// for time s: c'Mo = (cMc')⁻¹ cMo.
fn moved(c_m_o: &Isometry3<f64>, v: &Vector6<f64>, s: f64) -> Isometry3<f64> {
    exp_map(v, s).inverse() * c_m_o
}

#[test]
fn point_xy_is_equation_11_at_a_hand_worked_point() {
    let (x, y, z) = (0.1, -0.2, 2.0);
    let l = point_xy(x, y, z);
    let expected = SMatrix::<f64, 2, 6>::new(
        -0.5, 0.0, 0.05, -0.02, -1.01, -0.2, //
        0.0, -0.5, -0.1, 1.04, 0.02, -0.1,
    );
    assert!(
        (l - expected).abs().max() < 1e-15,
        "L_x at (0.1, −0.2, 2) must be\n{expected}\ngot\n{l}"
    );
}

#[test]
fn point_xy_matches_finite_differences_of_the_projection() {
    let camera = Camera::viper_default();
    let mut rng = rng(10);
    for k in 0..500 {
        let o_p = random_point_in_front(&mut rng);
        let v = random_twist(&mut rng, 0.5, 1.0);
        let c_m_o = Isometry3::identity();
        let plus = camera.project_from(&moved(&c_m_o, &v, DT), &o_p);
        let minus = camera.project_from(&moved(&c_m_o, &v, -DT), &o_p);
        let now = camera.project(&o_p);
        let s_dot = [
            (plus.x - minus.x) / (2.0 * DT),
            (plus.y - minus.y) / (2.0 * DT),
        ];
        let l_v = point_xy(now.x, now.y, now.z) * v;
        for r in 0..2 {
            let err = (s_dot[r] - l_v[r]).abs();
            assert!(
                err < 1e-6 * (1.0 + l_v[r].abs()),
                "case {k}: row {r} of L v = {} but ṡ = {} (point {o_p}, twist {})",
                l_v[r],
                s_dot[r],
                v.transpose()
            );
        }
    }
}

#[test]
fn point_uv_matches_finite_differences_of_the_pixel_coordinates() {
    let camera = Camera::viper_default();
    let mut rng = rng(11);
    for k in 0..300 {
        let o_p = random_point_in_front(&mut rng);
        let v = random_twist(&mut rng, 0.5, 1.0);
        let c_m_o = Isometry3::identity();
        let plus = camera.project_from(&moved(&c_m_o, &v, DT), &o_p);
        let minus = camera.project_from(&moved(&c_m_o, &v, -DT), &o_p);
        let now = camera.project(&o_p);
        let s_dot = [
            (plus.u - minus.u) / (2.0 * DT),
            (plus.v - minus.v) / (2.0 * DT),
        ];
        let l_v = point_uv(camera.px, camera.py, now.x, now.y, now.z) * v;
        for r in 0..2 {
            let err = (s_dot[r] - l_v[r]).abs();
            assert!(
                err < 1e-6 * (1.0 + l_v[r].abs()),
                "case {k}: pixel row {r} of L v = {} but ṡ = {}",
                l_v[r],
                s_dot[r]
            );
        }
    }
}

/// ṡ of the PBVS feature by central differences against L v at the pose
/// c*Mc = `cd_m_c`.
fn assert_pbvs_matches_finite_differences(cd_m_c: &Isometry3<f64>, v: &Vector6<f64>, case: &str) {
    let cd_m_o = Isometry3::translation(0.05, -0.02, 0.6);
    let c_m_o = cd_m_c.inverse() * cd_m_o;
    let feature = |m: &Isometry3<f64>| {
        let (t, tu) = pbvs_feature(m, &cd_m_o);
        Vector6::new(t.x, t.y, t.z, tu.x, tu.y, tu.z)
    };
    let s = feature(&c_m_o);
    let s_dot = (feature(&moved(&c_m_o, v, DT)) - feature(&moved(&c_m_o, v, -DT))) / (2.0 * DT);
    let cd_r_c = cd_m_c.rotation.to_rotation_matrix().into_inner();
    let tu = s.fixed_rows::<3>(3).into_owned();
    let l_v = pbvs(&cd_r_c, &tu) * v;
    let err = (s_dot - l_v).abs().max();
    assert!(
        err < 1e-6 * (1.0 + l_v.abs().max()),
        "{case}: L v = {} but ṡ = {} (θ = {})",
        l_v.transpose(),
        s_dot.transpose(),
        tu.norm()
    );
}

#[test]
fn pbvs_matches_finite_differences_of_the_feature() {
    let mut rng = rng(12);
    for k in 0..500 {
        let cd_m_c = random_pose(&mut rng, 0.5, 0.9 * PI);
        let v = random_twist(&mut rng, 0.5, 1.0);
        assert_pbvs_matches_finite_differences(&cd_m_c, &v, &format!("random case {k}"));
    }
}

#[test]
fn pbvs_matches_finite_differences_near_the_goal() {
    let mut rng = rng(13);
    for k in 0..100 {
        let cd_m_c = random_pose(&mut rng, 1e-3, 1e-3);
        let v = random_twist(&mut rng, 0.5, 1.0);
        assert_pbvs_matches_finite_differences(&cd_m_c, &v, &format!("near-goal case {k}"));
    }
}

#[test]
fn pbvs_matches_finite_differences_close_to_a_half_turn() {
    let mut rng = rng(15);
    for k in 0..100 {
        let axis = common::random_axis(&mut rng);
        let rotation = kinematics::nalgebra::UnitQuaternion::from_scaled_axis(axis * (PI - 1e-3));
        let cd_m_c = Isometry3::from_parts(common::random_vec3(&mut rng, 0.5).into(), rotation);
        let v = random_twist(&mut rng, 0.5, 1.0);
        assert_pbvs_matches_finite_differences(&cd_m_c, &v, &format!("half-turn case {k}"));
    }
}

#[test]
fn pbvs_feature_is_zero_at_the_goal_and_reads_the_desired_to_current_pose() {
    let mut rng = rng(14);
    let cd_m_o = random_pose(&mut rng, 0.5, 2.0);
    let (t, tu) = pbvs_feature(&cd_m_o, &cd_m_o);
    assert!(
        t.norm() < 1e-15 && tu.norm() < 1e-15,
        "feature at the goal must be zero, got {t}, {tu}"
    );
    // Camera 0.1 m behind the desired one along its optical axis, turned 0.2
    // rad about it: c*Mc = (t = (0, 0, −0.1), θu = (0, 0, 0.2)).
    let cd_m_c = kinematics::twist::pose([0.0, 0.0, -0.1], [0.0, 0.0, 0.2]);
    let (t, tu) = pbvs_feature(&(cd_m_c.inverse() * cd_m_o), &cd_m_o);
    assert!(
        (t - cd_m_c.translation.vector).norm() < 1e-12,
        "t must be c*_t_c, got {t}"
    );
    assert!(
        (tu - kinematics::nalgebra::Vector3::new(0.0, 0.0, 0.2)).norm() < 1e-12,
        "θu must be that of c*Rc, got {tu}"
    );
}

#[test]
fn pbvs_at_zero_rotation_is_block_diagonal_rotation_and_identity() {
    let r = from_thetau(&kinematics::nalgebra::Vector3::new(0.3, -0.2, 0.1)).into_inner();
    let l = pbvs(&r, &kinematics::nalgebra::Vector3::zeros());
    assert!(
        (l.fixed_view::<3, 3>(0, 0) - r).abs().max() < 1e-15,
        "top-left block must be c*Rc"
    );
    assert!(
        (l.fixed_view::<3, 3>(3, 3) - Matrix3::identity())
            .abs()
            .max()
            < 1e-15,
        "L_θu(0) must be I"
    );
    assert!(
        l.fixed_view::<3, 3>(0, 3).abs().max() == 0.0
            && l.fixed_view::<3, 3>(3, 0).abs().max() == 0.0,
        "off-diagonal blocks must be zero"
    );
}
