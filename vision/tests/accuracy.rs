//! The detector against the renderer's ground truth: noise-free 640×480
//! frames of a 36h11 tag from several poses; the corners (servod's pixel
//! convention and order) must match the projected tag corners with an RMS
//! error ≤ 0.1 px, and a lost tag must give no points.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use render::{Options, Renderer, TagBoard, Target};
use shm_types::{CameraIntrinsics, ImageEncoding};
use vision::detect::{DetectorOptions, FrameView, TagDetector};
use vision::features::{sensor_sample, FrameStamps};

const TAG_M: f64 = 0.1;

fn camera() -> CameraIntrinsics {
    CameraIntrinsics {
        px: 600.0,
        py: 600.0,
        u0: 320.3,
        v0: 239.7,
        width_px: 640.0,
        height_px: 480.0,
    }
}

/// Tag at `z` m, rotated by `tilt` rad about an axis in the image plane
/// (angle `axis` from x) and `roll` about the optical axis, offset in x, y.
fn pose(z: f64, tilt: f64, axis: f64, roll: f64, dx: f64, dy: f64) -> Isometry3<f64> {
    let a = Vector3::new(axis.cos(), axis.sin(), 0.0);
    let r = UnitQuaternion::from_scaled_axis(a * tilt)
        * UnitQuaternion::from_scaled_axis(Vector3::z() * roll);
    Isometry3::from_parts(Translation3::new(dx, dy, z), r)
}

fn poses() -> Vec<Isometry3<f64>> {
    let d = std::f64::consts::PI / 180.0;
    vec![
        pose(0.5, 0.0, 0.0, 0.0, 0.0, 0.0),
        pose(0.35, 0.0, 0.0, 10.0 * d, 0.02, -0.01),
        pose(0.6, 20.0 * d, 0.0, 0.0, -0.03, 0.02),
        pose(0.45, 30.0 * d, 90.0 * d, 25.0 * d, 0.01, 0.03),
        pose(0.7, 40.0 * d, 45.0 * d, -60.0 * d, 0.05, 0.0),
        pose(0.4, 15.0 * d, 120.0 * d, 170.0 * d, -0.04, -0.03),
        pose(0.8, 10.0 * d, 200.0 * d, 95.0 * d, 0.06, 0.04),
    ]
}

/// Squared corner errors of one render + detection (None: not detected).
fn errors(
    r: &mut Renderer,
    det: &mut TagDetector,
    c_m_o: &Isometry3<f64>,
    frame: u64,
    encoding: ImageEncoding,
) -> Option<Vec<f64>> {
    let cam = camera();
    let mut img = vec![0u8; Renderer::frame_bytes(&cam, encoding)];
    let truth = r.render(c_m_o, &cam, encoding, frame, &mut img).unwrap();
    assert!(truth.all_visible, "test pose must show the whole tag");
    let view = FrameView {
        encoding,
        width_px: 640,
        height_px: 480,
        stride_bytes: 640 * encoding.bytes_per_pixel(),
        pixels: &img,
        camera: cam,
    };
    let s = det.detect(&view)?;
    Some(
        s.corners_px
            .iter()
            .zip(&truth.points_px)
            .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
            .collect(),
    )
}

fn detector(decimate: f32) -> TagDetector {
    let opts = DetectorOptions {
        quad_decimate: decimate,
        ..DetectorOptions::default()
    };
    TagDetector::new(opts, Some(7), TAG_M).unwrap()
}

#[test]
fn noise_free_corners_are_within_a_tenth_of_a_pixel_rms() {
    let mut r = Renderer::new(Target::Tag(TagBoard::new(7, TAG_M)), Options::default()).unwrap();
    for decimate in [1.0, 2.0] {
        let mut det = detector(decimate);
        let mut sq = Vec::new();
        for (i, p) in poses().iter().enumerate() {
            let e = errors(&mut r, &mut det, p, i as u64, ImageEncoding::Mono8)
                .unwrap_or_else(|| panic!("pose {i} not detected (decimate {decimate})"));
            let worst = e.iter().cloned().fold(0.0, f64::max).sqrt();
            assert!(
                worst < 0.5,
                "pose {i}: a corner {worst} px off (order or convention wrong)"
            );
            sq.extend(e);
        }
        let rms = (sq.iter().sum::<f64>() / sq.len() as f64).sqrt();
        println!(
            "decimate {decimate}: corner RMS {rms:.4} px over {} corners",
            sq.len()
        );
        assert!(
            rms <= 0.1,
            "corner RMS {rms} px > 0.1 px (decimate {decimate})"
        );
    }
}

#[test]
fn rgb_frames_detect_like_mono_frames() {
    let mut r = Renderer::new(Target::Tag(TagBoard::new(7, TAG_M)), Options::default()).unwrap();
    let mut det = detector(2.0);
    let p = &poses()[3];
    let mono = errors(&mut r, &mut det, p, 0, ImageEncoding::Mono8).expect("mono8 detected");
    let rgb = errors(&mut r, &mut det, p, 0, ImageEncoding::Rgb8).expect("rgb8 detected");
    for (a, b) in mono.iter().zip(&rgb) {
        assert!((a.sqrt() - b.sqrt()).abs() < 0.05, "{a} vs {b}");
    }
}

#[test]
fn the_pose_gives_the_depth_and_the_sample_is_servod_s_square_target() {
    let mut r = Renderer::new(Target::Tag(TagBoard::new(7, TAG_M)), Options::default()).unwrap();
    let mut det = detector(2.0);
    let cam = camera();
    let c_m_o = poses()[2];
    let mut img = vec![0u8; 640 * 480];
    let truth = r
        .render(&c_m_o, &cam, ImageEncoding::Mono8, 0, &mut img)
        .unwrap();
    let view = FrameView {
        encoding: ImageEncoding::Mono8,
        width_px: 640,
        height_px: 480,
        stride_bytes: 640,
        pixels: &img,
        camera: cam,
    };
    let sighting = det.detect(&view).expect("detected");
    let stamps = FrameStamps {
        seq: 1,
        exposure_ns: 42,
        joint_seq: 9,
        frame_period_ns: 0,
    };
    let s = sensor_sample(Some(&sighting), &cam, TAG_M, stamps);
    assert_eq!(s.n_points, 4);
    assert_eq!((s.stamp_ns, s.joint_seq), (42, 9));
    for i in 0..4 {
        let rel = (s.points[i].z_m - truth.depths_m[i]).abs() / truth.depths_m[i];
        assert!(
            rel < 0.01,
            "corner {i}: depth {} vs {}",
            s.points[i].z_m,
            truth.depths_m[i]
        );
        let x = (truth.points_px[i][0] - cam.u0) / cam.px;
        assert!(
            (s.points[i].x - x).abs() < 0.1 / cam.px * 3.0,
            "normalised x of corner {i}"
        );
    }
    // The model is the target viper-sim uses for a square of the tag size.
    assert_eq!(s.o_p_points_m[0], [-0.05, -0.05, 0.0]);
    assert_eq!(s.o_p_points_m[2], [0.05, 0.05, 0.0]);
    let t = c_m_o.translation.vector;
    assert!((s.c_t_o_m[2] - t.z).abs() < 0.01 * t.z, "pose depth");
}

#[test]
fn a_frame_without_the_tag_gives_no_points() {
    let mut r = Renderer::new(Target::Tag(TagBoard::new(7, TAG_M)), Options::default()).unwrap();
    let cam = camera();
    let mut img = vec![0u8; 640 * 480];
    // Looking away: the tag is behind the camera.
    let away = pose(-0.5, 0.0, 0.0, 0.0, 0.0, 0.0);
    r.render(&away, &cam, ImageEncoding::Mono8, 0, &mut img)
        .unwrap();
    let view = FrameView {
        encoding: ImageEncoding::Mono8,
        width_px: 640,
        height_px: 480,
        stride_bytes: 640,
        pixels: &img,
        camera: cam,
    };
    let mut det = detector(2.0);
    assert!(det.detect(&view).is_none());
    // Another id than the one asked for is not the target either.
    let mut seen = vec![0u8; 640 * 480];
    r.render(&poses()[0], &cam, ImageEncoding::Mono8, 0, &mut seen)
        .unwrap();
    let mut other = TagDetector::new(DetectorOptions::default(), Some(8), TAG_M).unwrap();
    let seen_view = FrameView {
        pixels: &seen,
        ..view
    };
    assert!(other.detect(&seen_view).is_none(), "id 7 is not id 8");
    assert!(det.detect(&seen_view).is_some(), "id 7 is seen");
    let s = sensor_sample(None, &cam, TAG_M, FrameStamps::default());
    assert_eq!(s.n_points, 0);
    // A view whose sizes do not add up is refused, not read out of bounds.
    let short = FrameView {
        pixels: &seen[..1000],
        ..view
    };
    assert!(det.detect(&short).is_none());
}
