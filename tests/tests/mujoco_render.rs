//! The MuJoCo plant's rendered flange camera (`plants/mujoco/render.py`,
//! `--render on`) against the plant's own exact features, through real
//! processes in lockstep (servod servoing the Panda while the plant renders):
//! an independent AprilTag detector (the AprilTag 3 C library through
//! `pupil-apriltags`, `plants/mujoco/detect_frames.py`) finds the tag in
//! every frame with its corners within a stated tolerance of the exact
//! projections; the scene is lit (not black, black and white apart); noisy
//! frames are still detected; two runs render the same bytes; and the render
//! time per frame is printed for EGL and OSMesa (no threshold: the machine
//! is shared), with `--gl auto` falling back to OSMesa when EGL has no
//! driver.

use serde_json::Value;
use shm_types::image::open_image_service;
use shm_types::{FrameGate, ImageEncoding, ServiceNames};
use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;
use tests::{python, temp_file, watch_telemetry, Rig};

const PLANT: &str = "plants/mujoco/plant.py";
const DETECT: &str = "plants/mujoco/detect_frames.py";
const BENCH: &str = "plants/mujoco/render.py";

/// Corner error RMS (detected − exact, px) allowed on noise-free 640×480
/// frames; measured about 0.08 px.
const CLEAN_RMS_PX: f64 = 0.15;
/// Worst single corner on noise-free frames, px.
const CLEAN_MAX_PX: f64 = 0.5;
/// Mean offset of the corners along u or v, px: 0.5 if the half-pixel
/// convention of AprilTag and the plant's projections were mixed up.
const MEAN_OFFSET_PX: f64 = 0.1;
/// Corner error RMS allowed with Gaussian noise of σ = 4 grey levels, px.
const NOISY_RMS_PX: f64 = 0.5;
/// A lit frame: mean grey level at least this (a dark scene is below 30).
const MIN_MEAN_GREY: f64 = 60.0;
/// Black and white of the tag apart by at least this (5th to 95th percentile).
const MIN_CONTRAST: f64 = 150.0;

/// One rendering rig at a time: they share 2 cores.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn servod_args() -> Vec<String> {
    let root = python::workspace_root();
    let config = root.join("plants/mujoco/servod-panda.toml");
    vec![
        "--robot".into(),
        format!("urdf:{}", root.join("robots/panda/panda.urdf").display()),
        "--base".into(),
        "panda_link0".into(),
        "--tip".into(),
        "panda_link8".into(),
        "--config".into(),
        config.display().to_string(),
        "--lockstep".into(),
        "--scheme".into(),
        "classic".into(),
    ]
}

/// A frame as a Rust subscriber of `<ns>/image` received it.
#[derive(Debug, Clone, Copy)]
struct SeenFrame {
    seq: u64,
    joint_seq: u64,
    exposure_stamp_ns: u64,
    width_px: u32,
    height_px: u32,
    encoding: u32,
    px: f64,
    u0: f64,
    v0: f64,
    crc32: u32,
}

/// CRC-32 (IEEE, zlib's), to compare the pixels with the PNG files' record.
fn crc32(bytes: &[u8]) -> u32 {
    let mut table = [0u32; 256];
    for (i, t) in table.iter_mut().enumerate() {
        let mut c = i as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
        *t = c;
    }
    !bytes.iter().fold(!0u32, |c, &b| {
        table[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8)
    })
}

/// Subscribes to `<ns>/image` with the contract's opener (before the plant
/// starts, so no frame is missed) and checks every frame with `FrameGate`.
struct ImageWatch {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<(Vec<SeenFrame>, FrameGate)>>,
}

impl ImageWatch {
    fn start(ns: &str) -> Self {
        use iceoryx2::prelude::*;
        let names = ServiceNames::new(ns).expect("namespace");
        let stop = Arc::new(AtomicBool::new(false));
        let st = stop.clone();
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            set_log_level_from_env_or(LogLevel::Error);
            let node = NodeBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .expect("node");
            let service = open_image_service(&node, &names.image).expect("image service");
            let sub = service
                .subscriber_builder()
                .buffer_size(shm_types::services::qos::IMAGE_BUFFER)
                .create()
                .expect("image subscriber");
            let _ = ready_tx.send(());
            let (mut seen, mut gate) = (Vec::new(), FrameGate::default());
            while !st.load(Ordering::Relaxed) {
                while let Ok(Some(sample)) = sub.receive() {
                    let f = &*sample;
                    if gate.check(f).is_ok() {
                        let h = f.header;
                        seen.push(SeenFrame {
                            seq: h.seq,
                            joint_seq: h.joint_seq,
                            exposure_stamp_ns: h.exposure_stamp_ns,
                            width_px: h.width_px,
                            height_px: h.height_px,
                            encoding: h.encoding,
                            px: h.camera.px,
                            u0: h.camera.u0,
                            v0: h.camera.v0,
                            crc32: crc32(f.pixels()),
                        });
                    }
                }
                std::thread::sleep(Duration::from_micros(500));
            }
            (seen, gate)
        });
        ready_rx
            .recv_timeout(Duration::from_secs(20))
            .expect("subscribed to the image service");
        Self {
            stop,
            thread: Some(thread),
        }
    }

    fn finish(mut self) -> (Vec<SeenFrame>, FrameGate) {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .take()
            .expect("running")
            .join()
            .expect("image watcher")
    }
}

impl Drop for ImageWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A lockstep run of servod and the rendering plant for `sim_s` simulated
/// seconds, frames written to `frames`; returns the plant's report.
fn render_run(label: &str, sim_s: f64, frames: &Path, extra: &[&str]) -> Value {
    render_run_watched(label, sim_s, frames, extra, false).0
}

/// [`render_run`], with the frames of `<ns>/image` when `watch`.
fn render_run_watched(
    label: &str,
    sim_s: f64,
    frames: &Path,
    extra: &[&str],
    watch: bool,
) -> (Value, Option<(Vec<SeenFrame>, FrameGate)>) {
    let mut rig = Rig::new(label);
    let images = watch.then(|| ImageWatch::start(&rig.ns));
    let stats = temp_file(&format!("{}.json", rig.ns), "");
    let mut args: Vec<String> = vec![
        "--namespace".into(),
        rig.ns.clone(),
        "--lockstep".into(),
        "--duration".into(),
        sim_s.to_string(),
        "--render".into(),
        "on".into(),
        // servod servoes on the exact features; the frames are checked apart.
        "--exact-features".into(),
        "--frames-out".into(),
        frames.display().to_string(),
        "--stats-out".into(),
        stats.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    rig.plant = Some(python::spawn(PLANT, &args));
    let daemon = servod_args();
    let refs: Vec<&str> = daemon.iter().map(String::as_str).collect();
    rig.start_daemon(&refs);
    rig.wait_ready(Duration::from_secs(60));
    let telemetry = watch_telemetry(&rig.ns);
    let (first, last) = rig.finish_lockstep_run(&telemetry, Duration::from_secs(300));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).expect("the plant wrote its report"))
            .expect("the plant's report is JSON");
    eprintln!(
        "{label}: servod {first:.1} px → {:.2} px in {sim_s} s simulated; camera {}",
        last.error_px, report["camera"]
    );
    (report, images.map(ImageWatch::finish))
}

/// `frames.jsonl`, one JSON value per frame.
fn frame_lines(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("frames.jsonl"))
        .expect("frames.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

fn detect(frames: &Path) -> Value {
    let out = python::run_script(DETECT, &[frames.to_str().expect("utf-8 temp path")]);
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("detector report {out:?}: {e}"))
}

fn f(v: &Value, path: &[&str]) -> f64 {
    path.iter()
        .fold(v, |v, k| &v[*k])
        .as_f64()
        .unwrap_or_else(|| panic!("{path:?} is a number in {v}"))
}

fn count(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} is a count in {v}"))
}

/// Frames exposed at 0, 1/30 s, … and published 20 ms later, within `sim_s`.
fn expected_frames(sim_s: f64) -> u64 {
    ((sim_s - 0.020) * 30.0).floor() as u64 + 1
}

#[test]
fn rendered_frames_show_the_tag_corners_where_the_plant_projects_them() {
    let _serial = one_at_a_time();
    let dir = tempfile::tempdir().expect("temp dir");
    let sim_s = 2.0;
    let (report, images) = render_run_watched("mj-render", sim_s, dir.path(), &[], true);
    let cam = &report["camera"];
    let published = count(cam, "frames_published");
    assert_eq!(
        published,
        expected_frames(sim_s),
        "30 Hz for {sim_s} s simulated, 20 ms exposure → publication: {cam}"
    );
    let d = detect(dir.path());
    eprintln!("mujoco-render | clean 640x480 | pupil-apriltags {d}");
    assert_eq!(count(&d, "frames"), published, "every frame on disk: {d}");
    assert_eq!(
        count(&d, "detected"),
        published,
        "tag 36h11 id 0 found in every frame (the drawn code word decodes): {d}"
    );
    let rms = f(&d, &["corner_error_px", "rms"]);
    let max = f(&d, &["corner_error_px", "max"]);
    assert!(
        rms <= CLEAN_RMS_PX && max <= CLEAN_MAX_PX,
        "corners within {CLEAN_RMS_PX} px RMS, {CLEAN_MAX_PX} px max of the exact projections: {d}"
    );
    for axis in ["mean_u", "mean_v"] {
        let m = f(&d, &["corner_error_px", axis]);
        assert!(
            m.abs() <= MEAN_OFFSET_PX,
            "no offset along {axis} (pixel-centre conventions agree): {m} px in {d}"
        );
    }
    assert!(
        f(&d, &["mean_grey", "min"]) >= MIN_MEAN_GREY,
        "the scene is lit: {d}"
    );
    assert!(
        f(&d, &["contrast_p5_p95", "min"]) >= MIN_CONTRAST,
        "the tag's black and white are apart: {d}"
    );
    // The same frames reached a Rust subscriber of the image service, whole.
    let (seen, gate) = images.expect("watched");
    assert_eq!(
        gate.rejects.total(),
        0,
        "no frame refused by FrameGate: {:?}",
        gate.rejects
    );
    let lines = frame_lines(dir.path());
    assert_eq!(
        seen.len(),
        lines.len(),
        "every frame received on <ns>/image: {} of {}",
        seen.len(),
        lines.len()
    );
    for (i, (s, l)) in seen.iter().zip(&lines).enumerate() {
        assert_eq!(s.seq, i as u64 + 1, "frame seq counts frames: {s:?}");
        assert_eq!(
            (s.width_px, s.height_px, s.encoding),
            (640, 480, ImageEncoding::Mono8.code()),
            "640x480 mono8: {s:?}"
        );
        assert_eq!(
            (s.joint_seq, s.exposure_stamp_ns, u64::from(s.crc32)),
            (
                count(l, "joint_seq"),
                count(l, "exposure_stamp_ns"),
                count(l, "crc32")
            ),
            "the published frame is the one written as PNG, of the same joint sample: {s:?} vs {l}"
        );
        assert!(
            s.px == f(l, &["intrinsics", "px"]) && s.u0 == 319.5 && s.v0 == 239.5,
            "the header carries the renderer's intrinsics: {s:?}"
        );
    }
}

#[test]
fn noisy_frames_are_still_detected_and_their_corner_error_is_bounded() {
    let _serial = one_at_a_time();
    let dir = tempfile::tempdir().expect("temp dir");
    let report = render_run(
        "mj-render-noise",
        1.0,
        dir.path(),
        &["--image-service", "off", "--noise", "4", "--seed", "7"],
    );
    let d = detect(dir.path());
    eprintln!("mujoco-render | noise σ=4 640x480 | pupil-apriltags {d}");
    let published = count(&report["camera"], "frames_published");
    assert!(published > 0, "frames were published: {report}");
    assert_eq!(
        count(&d, "detected"),
        published,
        "the tag is found in every noisy frame: {d}"
    );
    let rms = f(&d, &["corner_error_px", "rms"]);
    assert!(
        rms <= NOISY_RMS_PX,
        "noisy corners within {NOISY_RMS_PX} px RMS: {d}"
    );
}

#[test]
fn two_lockstep_runs_render_the_same_bytes() {
    let _serial = one_at_a_time();
    let a = tempfile::tempdir().expect("temp dir");
    let b = tempfile::tempdir().expect("temp dir");
    let extra = ["--image-service", "off", "--noise", "3", "--fps", "60"];
    render_run("mj-render-det-a", 0.5, a.path(), &extra);
    render_run("mj-render-det-b", 0.5, b.path(), &extra);
    let mut names: Vec<_> = std::fs::read_dir(a.path())
        .expect("frames of run a")
        .map(|e| e.expect("entry").file_name())
        .filter(|n| n.to_string_lossy().ends_with(".png"))
        .collect();
    names.sort();
    assert!(names.len() >= 25, "60 Hz for 0.5 s: {} frames", names.len());
    for n in &names {
        let x = std::fs::read(a.path().join(n)).expect("frame of run a");
        let y =
            std::fs::read(b.path().join(n)).unwrap_or_else(|e| panic!("run b has {n:?} too: {e}"));
        assert!(x == y, "{n:?} differs between two lockstep runs");
    }
    let seqs = |p: &Path| -> Vec<(u64, u64)> {
        frame_lines(p)
            .iter()
            .map(|v| (count(v, "joint_seq"), count(v, "sim_time_ns")))
            .collect()
    };
    assert_eq!(
        seqs(a.path()),
        seqs(b.path()),
        "the same frames at the same samples"
    );
}

/// `render.py`'s benchmark with `--gl backend`, the environment given.
fn bench(backend: &str, env: &[(&str, &str)]) -> Value {
    let root = python::workspace_root();
    let out = Command::new(python::venv())
        .arg(root.join(BENCH))
        .args(["--gl", backend, "--frames", "30", "--json"])
        .envs(env.iter().copied())
        .current_dir(&root)
        .output()
        .expect("run the render benchmark");
    assert!(
        out.status.success(),
        "render.py --gl {backend} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("bench output {text:?}: {e}"))
}

#[test]
fn render_time_per_frame_is_measured_with_egl_and_osmesa_and_auto_falls_back_to_osmesa() {
    let _serial = one_at_a_time();
    let egl = bench("egl", &[]);
    let osmesa = bench("osmesa", &[]);
    for b in [&egl, &osmesa] {
        eprintln!(
            "mujoco-render | {} 640x480 mono8 | render ms/frame median {:.2} p90 {:.2} max {:.2}",
            b["gl"],
            f(b, &["ms_per_frame", "median"]),
            f(b, &["ms_per_frame", "p90"]),
            f(b, &["ms_per_frame", "max"])
        );
        assert!(f(b, &["mean_grey"]) >= MIN_MEAN_GREY, "a lit frame: {b}");
    }
    let diff = (f(&egl, &["mean_grey"]) - f(&osmesa, &["mean_grey"])).abs();
    assert!(
        diff < 2.0,
        "EGL and OSMesa draw the same scene: {egl} vs {osmesa}"
    );
    // No EGL vendor library: libglvnd finds no driver, EGL cannot make a context.
    let fallback = bench(
        "auto",
        &[(
            "__EGL_VENDOR_LIBRARY_FILENAMES",
            "/nonexistent/egl_vendor.json",
        )],
    );
    assert_eq!(
        fallback["gl"], "osmesa",
        "--gl auto renders with OSMesa where EGL fails: {fallback}"
    );
    assert_eq!(
        bench("auto", &[])["gl"],
        "egl",
        "--gl auto prefers EGL where it works"
    );
}

/// The Python side of the image payload: good frames arrive whole at a Rust
/// reader; frames a reader would refuse are refused by the publisher itself
/// (counted, nothing sent, no crash).
const PUBLISHER: &str = r#"
import json, math, sys
import numpy as np
from servod import ImagePublisher
from servod.image import intrinsics
pub = ImagePublisher(sys.argv[1])
k = intrinsics(869.0, 869.0, 319.5, 239.5, 640, 480)
img = (np.arange(640 * 480) % 251).astype(np.uint8).reshape(480, 640)
rgb = np.full((720, 1280, 3), 7, dtype=np.uint8)
k_hd = intrinsics(900.0, 900.0, 639.5, 359.5, 1280, 720)
reasons = []
def send(*a, **kw):
    seq = pub.publish(*a, **kw)
    if seq is None:
        reasons.append(pub.last_refusal)
send(img, 1_000, k, joint_seq=5)
send(rgb, 2_000, k_hd)
send(img, 1_500, k)                                     # exposure before the previous
send(img, 3_000, k_hd)                                  # intrinsics of another size
send(np.zeros((800, 1400), np.uint8), 3_000, k)         # beyond 1280x720
send(img, 3_000, intrinsics(math.nan, 869.0, 319.5, 239.5, 640, 480))
send(img.astype(np.float32), 3_000, k)                  # not uint8
send(img, 4_000, k, stamp_ns=3_999)                     # published before exposed
print(json.dumps({"published": pub.published, "refused": pub.refused, "reasons": reasons}))
"#;

#[test]
fn the_python_image_publisher_sends_whole_frames_and_refuses_what_a_reader_would() {
    let ns = tests::unique_namespace("py-image");
    let watch = ImageWatch::start(&ns);
    let out = python::run_code(PUBLISHER, &[&ns]);
    std::thread::sleep(Duration::from_millis(300));
    let (seen, gate) = watch.finish();
    let r: Value = serde_json::from_str(out.trim()).expect("the publisher's JSON");
    assert_eq!(count(&r, "published"), 2, "two good frames: {r}");
    assert_eq!(count(&r, "refused"), 6, "six bad ones refused: {r}");
    assert_eq!(
        gate.rejects.total(),
        0,
        "nothing malformed reached the reader"
    );
    assert_eq!(seen.len(), 2, "both good frames received: {seen:?}");
    let mono: Vec<u8> = (0..640 * 480).map(|i| (i % 251) as u8).collect();
    let (a, b) = (seen[0], seen[1]);
    assert_eq!(
        (a.seq, a.joint_seq, a.exposure_stamp_ns, a.crc32),
        (1, 5, 1_000, crc32(&mono)),
        "the mono8 frame whole, with its joint seq and exposure stamp: {a:?}"
    );
    assert_eq!(
        (b.width_px, b.height_px, b.encoding, b.crc32),
        (
            1280,
            720,
            ImageEncoding::Rgb8.code(),
            crc32(&vec![7u8; 1280 * 720 * 3])
        ),
        "the 1280x720 rgb8 frame whole: {b:?}"
    );
}
