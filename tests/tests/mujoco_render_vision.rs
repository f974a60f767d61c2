//! The camera in the loop on the MuJoCo Panda, in lockstep: the plant renders
//! its flange camera (`plants/mujoco/plant.py --render on`, no exact features
//! published), `servod-vision` detects the AprilTag in each frame from
//! `<ns>/image` and publishes the corners as `SensorSample`s with the frame's
//! joint seq, and servod servoes on them until the image error converges.
//!
//! Lockstep pairs every joint sample with the camera sample of the same
//! instant, so the camera runs at the plant's rate here (10 ms periods, 100
//! frames per simulated second, no publication latency); servod waits up to
//! 2 s of wall time for the detector's sample (`--max-sample-age-ms`), so the
//! run does not depend on how fast the machine renders and detects.

use std::time::Duration;
use tests::{python, temp_file, watch_telemetry, Proc, Rig};

const PLANT: &str = "plants/mujoco/plant.py";
/// Simulated seconds: classic IBVS (λ = 1.5 /s) converges in about 4 s.
const SIM_S: f64 = 6.0;
/// Final image error through the rendered camera and the detector, px.
const CONVERGED_PX: f64 = 1.0;

#[test]
fn servod_converges_on_the_mujoco_panda_through_rendered_frames_and_servod_vision() {
    let mut rig = Rig::new("mj-vision");
    let root = python::workspace_root();
    let vision_stats = temp_file(&format!("{}-vision.jsonl", rig.ns), "");
    let plant_stats = temp_file(&format!("{}-plant.json", rig.ns), "");
    let vision = Proc::spawn(
        "servod-vision",
        &[
            "--namespace".to_string(),
            rig.ns.clone(),
            "--source".into(),
            "image".into(),
            "--tag-size-m".into(),
            "0.2".into(),
            "--tag-id".into(),
            "0".into(),
            "--log-level".into(),
            "warn".into(),
            "--stats-out".into(),
            vision_stats.display().to_string(),
        ],
    );
    let sim = SIM_S.to_string();
    let plant_args: Vec<String> = [
        "--namespace",
        &rig.ns,
        "--lockstep",
        "--duration",
        &sim,
        "--period-ms",
        "10",
        "--render",
        "on",
        "--fps",
        "100",
        "--latency-ms",
        "0",
        "--stats-out",
        plant_stats.to_str().expect("utf-8 temp path"),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    rig.plant = Some(python::spawn(PLANT, &plant_args));
    let urdf = format!("urdf:{}", root.join("robots/panda/panda.urdf").display());
    let config = root.join("plants/mujoco/servod-panda.toml");
    rig.start_daemon(&[
        "--robot",
        &urdf,
        "--base",
        "panda_link0",
        "--tip",
        "panda_link8",
        "--config",
        config.to_str().expect("utf-8 path"),
        "--lockstep",
        "--scheme",
        "classic",
        "--max-sample-age-ms",
        "2000",
    ]);
    rig.wait_ready(Duration::from_secs(60));
    let telemetry = watch_telemetry(&rig.ns);
    let (first, last) = rig.finish_lockstep_run(&telemetry, Duration::from_secs(900));
    drop(vision);
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&plant_stats).expect("the plant wrote its report"),
    )
    .expect("the plant's report is JSON");
    let records = std::fs::read_to_string(&vision_stats).unwrap_or_default();
    eprintln!(
        "mujoco-render-vision: {first:.1} px → {:.3} px in {SIM_S} s simulated through \
         render → servod-vision → servod; camera {}; servod-vision wrote {} frame records",
        last.error_px,
        report["camera"],
        records.lines().count()
    );
    assert!(first > 20.0, "the start is away from the goal: {first} px");
    assert_eq!(last.fault, 0, "no fault at the end: {last:?}");
    assert!(
        last.error_px.is_finite() && last.error_px < CONVERGED_PX,
        "servoing on detected corners converges below {CONVERGED_PX} px: {} px",
        last.error_px
    );
    let published = report["camera"]["frames_published"].as_u64().unwrap_or(0);
    assert!(
        published as f64 >= SIM_S * 100.0,
        "a frame every 10 ms period: {published} frames in {SIM_S} s"
    );
}
