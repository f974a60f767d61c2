//! Twist transforms, θu ↔ R, Rxyz angles and the exponential map.

mod common;

use common::{fd_twist, random_axis, random_pose, random_rotation, random_twist, random_vec3, rng};
use kinematics::nalgebra::{Isometry3, Matrix6, Rotation3, Vector3, Vector6};
use kinematics::twist::{
    exp_map, from_thetau, log_map, pose, rxyz, rxyz_angles, skew, thetau, velocity_twist,
};
use rand::Rng;
use std::f64::consts::PI;

#[test]
fn velocity_twist_a_to_b_to_a_returns_the_twist_itself() {
    let mut rng = rng(20);
    for k in 0..300 {
        let a_m_b = random_pose(&mut rng, 2.0, PI);
        let a_v_b = velocity_twist(&a_m_b);
        let b_v_a = velocity_twist(&a_m_b.inverse());
        let v = random_twist(&mut rng, 1.0, 1.0);
        let back = b_v_a * (a_v_b * v);
        assert!(
            (back - v).abs().max() < 1e-12,
            "case {k}: bVa aVb v must be v, got {} for {}",
            back.transpose(),
            v.transpose()
        );
        assert!(
            (a_v_b * b_v_a - Matrix6::identity()).abs().max() < 1e-12,
            "case {k}: aVb bVa must be I"
        );
    }
}

#[test]
fn velocity_twist_expresses_a_rigidly_attached_frames_twist() {
    // Frame b moves with body twist v_b; frame a is rigidly attached to b.
    // The twist of a in a, from finite differences, must be aVb v_b.
    let mut rng = rng(21);
    for k in 0..300 {
        let a_m_b = random_pose(&mut rng, 1.0, PI);
        let v_b = random_twist(&mut rng, 1.0, 1.0);
        let v_a = fd_twist(|s| a_m_b * exp_map(&v_b, s) * a_m_b.inverse(), 1e-6, true);
        let expected = velocity_twist(&a_m_b) * v_b;
        assert!(
            (v_a - expected).abs().max() < 1e-7,
            "case {k}: aVb v_b = {} but the attached frame moves with {}",
            expected.transpose(),
            v_a.transpose()
        );
    }
}

#[test]
fn velocity_twist_of_a_pure_translation_adds_the_lever_arm() {
    // b at (1, 0, 0) in a, same axes, spinning at 1 rad/s about z: a's
    // origin, one metre from the axis, moves at (0, −1, 0).
    let a_m_b = Isometry3::translation(1.0, 0.0, 0.0);
    let v_a = velocity_twist(&a_m_b) * Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let expected = Vector6::new(0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
    assert!(
        (v_a - expected).norm() < 1e-15,
        "expected {}, got {}",
        expected.transpose(),
        v_a.transpose()
    );
}

#[test]
fn skew_gives_the_cross_product() {
    let mut rng = rng(22);
    for _ in 0..100 {
        let (v, w) = (random_vec3(&mut rng, 3.0), random_vec3(&mut rng, 3.0));
        assert!(
            (skew(&v) * w - v.cross(&w)).norm() < 1e-14,
            "[v]× w must be v × w"
        );
        assert!(
            (skew(&v) + skew(&v).transpose()).norm() == 0.0,
            "[v]× must be skew-symmetric"
        );
    }
}

#[test]
fn rxyz_composes_x_then_y_then_z_as_visp() {
    // Rz(−90°) alone maps x to −y.
    let r = rxyz(0.0, 0.0, -PI / 2.0);
    assert!(
        (r * Vector3::x() + Vector3::y()).norm() < 1e-15,
        "Rz(−90°) x must be −y"
    );
    // Rx(90°) Ry(90°) x = Rx(90°) (0, 0, −1) = (0, 1, 0); the other order gives (0, 0, −1).
    let r = rxyz(PI / 2.0, PI / 2.0, 0.0);
    assert!(
        (r * Vector3::x() - Vector3::y()).norm() < 1e-15,
        "Rx Ry x must be y, got {}",
        r * Vector3::x()
    );
}

#[test]
fn rxyz_angles_round_trip_including_gimbal_lock() {
    let mut rng = rng(23);
    for k in 0..300 {
        let angles = [
            rng.gen_range(-PI..PI),
            rng.gen_range(-PI / 2.0..PI / 2.0),
            rng.gen_range(-PI..PI),
        ];
        let back = rxyz_angles(&rxyz(angles[0], angles[1], angles[2]));
        for i in 0..3 {
            assert!(
                (back[i] - angles[i]).abs() < 1e-9,
                "case {k}: angle {i} must be {}, got {}",
                angles[i],
                back[i]
            );
        }
    }
    let r = rxyz(0.3, PI / 2.0, -0.2);
    let back = rxyz_angles(&r);
    let again = rxyz(back[0], back[1], back[2]);
    assert!(
        (again.matrix() - r.matrix()).abs().max() < 1e-12,
        "at gimbal lock the angles must still rebuild R"
    );
}

#[test]
fn thetau_of_a_quarter_turn_about_z_is_pi_over_2_along_z() {
    let tu = thetau(&Rotation3::from_axis_angle(&Vector3::z_axis(), PI / 2.0));
    assert!(
        (tu - Vector3::new(0.0, 0.0, PI / 2.0)).norm() < 1e-15,
        "got {tu}"
    );
}

#[test]
fn thetau_and_from_thetau_round_trip_over_all_angles() {
    let mut rng = rng(24);
    for k in 0..1000 {
        let tu = random_axis(&mut rng) * rng.gen_range(0.0..PI - 1e-6);
        let back = thetau(&from_thetau(&tu));
        assert!(
            (back - tu).norm() < 1e-9,
            "case {k}: θu {tu} came back as {back}"
        );
    }
}

#[test]
fn thetau_round_trips_rotations_near_pi_and_at_pi() {
    let mut rng = rng(25);
    for k in 0..200 {
        let u = random_axis(&mut rng);
        for e in [1e-1, 1e-3, 1e-6, 1e-9, 1e-12, 0.0] {
            let theta = PI - e;
            let r = from_thetau(&(u * theta));
            let tu = thetau(&r);
            assert!(
                (tu.norm() - theta).abs() < 1e-9,
                "case {k}: |θu| must be {theta}, got {}",
                tu.norm()
            );
            let err = (from_thetau(&tu).matrix() - r.matrix()).abs().max();
            assert!(
                err < 1e-12,
                "case {k}: R(θu(R)) differs from R by {err:e} at θ = π − {e:e}"
            );
            // Below ~1e-8 from π the axis sign is not defined by R to rounding.
            let axis_err = (tu - u * theta).norm().min((tu + u * theta).norm());
            assert!(
                axis_err < 1e-8,
                "case {k}: θu must be ±θu at θ = π − {e:e}, got {tu} for {}",
                u * theta
            );
            if e >= 1e-6 {
                assert!(
                    (tu - u * theta).norm() < 1e-8,
                    "case {k}: axis sign must be kept at θ = π − {e:e}"
                );
            }
        }
    }
}

#[test]
fn thetau_is_accurate_for_tiny_angles() {
    let mut rng = rng(26);
    for _ in 0..100 {
        let u = random_axis(&mut rng);
        for theta in [1e-4, 1e-8, 1e-12, 1e-15, 0.0] {
            let tu = thetau(&from_thetau(&(u * theta)));
            assert!(
                (tu - u * theta).norm() <= 1e-15 + 1e-9 * theta,
                "θu at θ = {theta:e} must be {}, got {tu}",
                u * theta
            );
        }
    }
}

#[test]
fn pose_builds_translation_and_rotation() {
    let m = pose([0.1, -0.2, 0.3], [0.0, PI / 2.0, 0.0]);
    assert!(
        (m.translation.vector - Vector3::new(0.1, -0.2, 0.3)).norm() == 0.0,
        "translation"
    );
    assert!(
        (m.rotation * Vector3::z() - Vector3::x()).norm() < 1e-15,
        "Ry(90°) z must be x"
    );
}

#[test]
fn exp_map_starts_with_the_given_twist() {
    let mut rng = rng(27);
    for k in 0..200 {
        let v = random_twist(&mut rng, 1.0, 2.0);
        let d = fd_twist(|s| exp_map(&v, s), 1e-6, true);
        assert!(
            (d - v).abs().max() < 1e-8,
            "case {k}: d/dt exp_map(v, t) at 0 must be v = {}, got {}",
            v.transpose(),
            d.transpose()
        );
    }
}

#[test]
fn exp_map_is_a_one_parameter_group_and_log_map_inverts_it() {
    let mut rng = rng(28);
    for k in 0..300 {
        let v = random_twist(&mut rng, 1.0, 1.5);
        let (t1, t2) = (rng.gen_range(0.0..1.0), rng.gen_range(0.0..1.0));
        let lhs = exp_map(&v, t1) * exp_map(&v, t2);
        let rhs = exp_map(&v, t1 + t2);
        let err = (lhs.to_homogeneous() - rhs.to_homogeneous()).abs().max();
        assert!(
            err < 1e-12,
            "case {k}: exp(v t1) exp(v t2) must be exp(v (t1 + t2)), error {err:e}"
        );
        let back = log_map(&exp_map(&v, 1.0));
        assert!(
            (back - v).abs().max() < 1e-10,
            "case {k}: log(exp(v)) must be v = {}, got {}",
            v.transpose(),
            back.transpose()
        );
    }
    for tiny in [1e-6, 1e-10, 0.0] {
        let v = Vector6::new(0.3, -0.1, 0.2, tiny, -tiny, 0.5 * tiny);
        let back = log_map(&exp_map(&v, 1.0));
        assert!(
            (back - v).abs().max() < 1e-14,
            "log(exp(v)) with |ω| = {tiny:e} must be v, got {}",
            back.transpose()
        );
    }
}

#[test]
fn exp_map_of_a_pure_translation_or_rotation_is_that_motion() {
    let v = Vector6::new(0.1, 0.2, -0.3, 0.0, 0.0, 0.0);
    let m = exp_map(&v, 2.0);
    assert!(
        (m.translation.vector - Vector3::new(0.2, 0.4, -0.6)).norm() < 1e-15,
        "pure translation for 2 s"
    );
    assert!(m.rotation.angle() == 0.0, "no rotation");
    let mut rng = rng(29);
    let q = random_rotation(&mut rng, 2.0);
    let w = q.scaled_axis();
    let m = exp_map(&Vector6::new(0.0, 0.0, 0.0, w.x, w.y, w.z), 1.0);
    assert!(
        m.translation.vector.norm() < 1e-15,
        "pure rotation keeps the origin"
    );
    assert!(
        m.rotation.angle_to(&q) < 1e-12,
        "pure rotation must be exp([ω]×)"
    );
}
