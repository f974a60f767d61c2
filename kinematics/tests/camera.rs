//! Pinhole projection, pixel conversion and visibility at the image borders.

mod common;

use common::{random_point_in_front, random_pose, rng};
use kinematics::nalgebra::Point3;
use kinematics::Camera;

/// A camera whose border pixels have exact normalized coordinates:
/// x = (u − 320)/512, y = (v − 240)/512 are dyadic for integer u, v.
fn exact_camera() -> Camera {
    Camera::new(512.0, 512.0, 320.0, 240.0, 640.0, 480.0)
}

/// The camera-frame point at depth z that projects on pixel (u, v).
fn point_at_pixel(camera: &Camera, u: f64, v: f64, z: f64) -> Point3<f64> {
    let (x, y) = camera.to_normalized(u, v);
    Point3::new(x * z, y * z, z)
}

#[test]
fn viper_default_camera_has_the_documented_intrinsics() {
    let c = Camera::viper_default();
    assert_eq!(
        (c.px, c.py, c.u0, c.v0),
        (868.0, 869.0, 314.8, 254.1),
        "intrinsics"
    );
    assert_eq!((c.width, c.height), (640.0, 480.0), "image size");
}

#[test]
fn project_divides_by_depth_then_applies_the_intrinsics() {
    let p = Camera::viper_default().project(&Point3::new(0.1, -0.05, 0.5));
    assert!(
        (p.x - 0.2).abs() < 1e-15 && (p.y + 0.1).abs() < 1e-15,
        "x = X/Z, y = Y/Z, got {p:?}"
    );
    assert!(
        (p.u - (314.8 + 868.0 * 0.2)).abs() < 1e-12,
        "u = u0 + px x, got {}",
        p.u
    );
    assert!(
        (p.v - (254.1 - 86.9)).abs() < 1e-12,
        "v = v0 + py y, got {}",
        p.v
    );
    assert_eq!(p.z, 0.5, "depth");
    assert!(
        p.visible,
        "a point at (488.4, 167.2) px in front is visible"
    );
}

#[test]
fn visibility_includes_the_first_pixel_and_excludes_the_width_and_height() {
    let c = exact_camera();
    let cases = [
        (0.0, 0.0, true),
        (639.5, 479.5, true),
        (639.0, 0.0, true),
        (640.0, 100.0, false),
        (100.0, 480.0, false),
        (-0.5, 100.0, false),
        (100.0, -0.5, false),
        (0.0, 479.0, true),
    ];
    for (u, v, visible) in cases {
        for z in [0.5, 1.0, 2.0] {
            let p = c.project(&point_at_pixel(&c, u, v, z));
            assert_eq!(
                (p.u, p.v),
                (u, v),
                "the test point must land exactly on ({u}, {v})"
            );
            assert_eq!(
                p.visible, visible,
                "pixel ({u}, {v}) at depth {z}: visible must be {visible}"
            );
        }
    }
}

#[test]
fn points_behind_or_on_the_camera_plane_are_never_visible() {
    let c = exact_camera();
    // Behind: (X, Y, Z) = (0, 0, −1) projects on the principal point, yet Z < 0.
    let p = c.project(&Point3::new(0.0, 0.0, -1.0));
    assert_eq!(
        (p.u, p.v),
        (320.0, 240.0),
        "behind the camera the point still maps to the centre"
    );
    assert!(!p.visible, "a point behind the camera is not visible");
    // Mirror of an in-image point: x, y flip sign with Z.
    let p = c.project(&Point3::new(0.1, 0.1, -1.0));
    assert!(
        !p.visible,
        "a point behind the camera is not visible even inside the image bounds"
    );
    // On the camera plane: infinite or NaN coordinates, no panic, not visible.
    for q in [Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, -0.1, 0.0)] {
        let p = c.project(&q);
        assert!(!p.visible, "a point at Z = 0 is not visible ({q})");
    }
    assert!(
        !c.in_image(f64::NAN, 10.0),
        "NaN pixels are outside the image"
    );
}

#[test]
fn project_from_applies_the_pose_first() {
    let c = Camera::viper_default();
    let mut rng = rng(30);
    for _ in 0..100 {
        let c_m_o = random_pose(&mut rng, 0.5, 1.0);
        let o_p = random_point_in_front(&mut rng);
        let a = c.project_from(&c_m_o, &o_p);
        let b = c.project(&(c_m_o * o_p));
        assert_eq!(a, b, "project_from(cMo, oP) must equal project(cMo · oP)");
    }
}

#[test]
fn to_pixel_and_to_normalized_are_inverse() {
    let c = Camera::viper_default();
    for (u, v) in [(0.0, 0.0), (314.8, 254.1), (639.9, 479.9), (-20.0, 700.0)] {
        let (x, y) = c.to_normalized(u, v);
        let (u2, v2) = c.to_pixel(x, y);
        assert!(
            (u2 - u).abs() < 1e-12 && (v2 - v).abs() < 1e-12,
            "({u}, {v}) came back as ({u2}, {v2})"
        );
    }
    assert_eq!(
        c.to_normalized(314.8, 254.1),
        (0.0, 0.0),
        "principal point is (0, 0)"
    );
}
