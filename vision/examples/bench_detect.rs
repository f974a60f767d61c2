//! Detector speed and accuracy on rendered frames (BENCHMARKS.md, "Camera"):
//! 640×480 and 1280×720, clean and noisy (σ = 4 grey levels), five poses
//! of a 0.1 m 36h11 tag; ms per frame (median over the repetitions of every
//! frame) and corner RMS against the renderer's ground truth. The frames are
//! written as PGM with their truth, for ViSP's side
//! (`vision/benches/visp/run.sh DIR`).
//!
//! `cargo run --release -p vision --example bench_detect -- [DIR] [REPS] [DECIMATE]`

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use render::{write_pnm, Options, Renderer, TagBoard, Target};
use shm_types::{CameraIntrinsics, ImageEncoding};
use std::io::Write;
use std::time::Instant;
use vision::detect::{DetectorOptions, FrameView, TagDetector};

fn poses() -> Vec<Isometry3<f64>> {
    let d = std::f64::consts::PI / 180.0;
    let p = |z: f64, tilt: f64, axis: f64, roll: f64, dx: f64| {
        let a = Vector3::new(f64::cos(axis), f64::sin(axis), 0.0);
        Isometry3::from_parts(
            Translation3::new(dx, 0.01, z),
            UnitQuaternion::from_scaled_axis(a * tilt)
                * UnitQuaternion::from_scaled_axis(Vector3::z() * roll),
        )
    };
    vec![
        p(0.5, 0.0, 0.0, 0.0, 0.0),
        p(0.4, 20.0 * d, 0.0, 15.0 * d, 0.03),
        p(0.6, 35.0 * d, 60.0 * d, -40.0 * d, -0.04),
        p(0.8, 10.0 * d, 150.0 * d, 100.0 * d, 0.05),
        p(0.35, 25.0 * d, 250.0 * d, 200.0 * d, -0.02),
    ]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(
        args.next()
            .unwrap_or_else(|| "/tmp/servod-camera-bench".into()),
    );
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(20);
    let decimate: f32 = args.next().and_then(|s| s.parse().ok()).unwrap_or(2.0);
    std::fs::create_dir_all(&dir).expect("output dir");
    let mut truth_csv = std::fs::File::create(dir.join("truth.csv")).expect("truth.csv");
    writeln!(truth_csv, "file,u0,v0,u1,v1,u2,v2,u3,v3").unwrap();
    println!("| detector | frames | noise σ | ms/frame (median) | detected | corner RMS px |");
    println!("|---|---|---|---|---|---|");
    for (w, h) in [(640u32, 480u32), (1280, 720)] {
        let s = f64::from(w) / 640.0;
        let cam = CameraIntrinsics {
            px: 600.0 * s,
            py: 600.0 * s,
            u0: (320.0 - 0.5) * s + 0.3,
            v0: (240.0 - 0.5) * s - 0.2,
            width_px: f64::from(w),
            height_px: f64::from(h),
        };
        for sigma in [0.0, 4.0] {
            let opts = Options {
                noise_sigma: sigma,
                seed: 11,
                ..Options::default()
            };
            let mut r = Renderer::new(Target::Tag(TagBoard::new(3, 0.1)), opts).unwrap();
            let mut det = TagDetector::new(
                DetectorOptions {
                    quad_decimate: decimate,
                    ..DetectorOptions::default()
                },
                Some(3),
                0.1,
            )
            .unwrap();
            let (mut times, mut sq, mut found, mut n) = (Vec::new(), Vec::new(), 0, 0);
            for (i, pose) in poses().iter().enumerate() {
                let mut img = vec![0u8; (w * h) as usize];
                let t = r
                    .render(pose, &cam, ImageEncoding::Mono8, i as u64, &mut img)
                    .unwrap();
                let name = format!("{w}x{h}_s{sigma}_{i}.pgm");
                write_pnm(
                    &dir.join(&name),
                    ImageEncoding::Mono8,
                    w as usize,
                    h as usize,
                    &img,
                )
                .unwrap();
                let p = &t.points_px;
                writeln!(
                    truth_csv,
                    "{name},{},{},{},{},{},{},{},{}",
                    p[0][0], p[0][1], p[1][0], p[1][1], p[2][0], p[2][1], p[3][0], p[3][1]
                )
                .unwrap();
                let view = FrameView {
                    encoding: ImageEncoding::Mono8,
                    width_px: w as usize,
                    height_px: h as usize,
                    stride_bytes: w as usize,
                    pixels: &img,
                    camera: cam,
                };
                n += 1;
                let mut last = None;
                for _ in 0..reps {
                    let t0 = Instant::now();
                    last = det.detect(&view);
                    times.push(t0.elapsed().as_secs_f64() * 1e3);
                }
                if let Some(s) = last {
                    found += 1;
                    for (a, b) in s.corners_px.iter().zip(p) {
                        sq.push((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2));
                    }
                }
            }
            times.sort_by(f64::total_cmp);
            let rms = (sq.iter().sum::<f64>() / sq.len().max(1) as f64).sqrt();
            println!(
                "| servod-vision (AprilTag 3, decimate {decimate}) | {w}×{h} | {sigma} | {:.2} | {found}/{n} | {rms:.3} |",
                times[times.len() / 2]
            );
        }
    }
    eprintln!("frames and truth.csv in {}", dir.display());
}
