//! The camera in the loop, through the real binaries: viper-sim renders its
//! eye-in-hand view of an AprilTag 36h11 board on `<ns>/image`,
//! servod-vision detects the tag and publishes the `SensorSample`s, servod
//! servoes on them.
//!
//! In lockstep, until servod fuses samples of two rates (issue 23), the
//! camera runs at the plant rate: the plant's period is 10 ms (a 100 Hz
//! camera), so each frame answers its own joint sample; servod's lockstep
//! grace (`--max-sample-age-ms`) is raised so that a slow render or
//! detection on a loaded machine never counts as a missing frame.

use serde_json::Value;
use std::time::Duration;
use tests::{temp_file, watch_commands, watch_sensor, Proc, Rig};

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

/// Plant flags for a rendered 320×240 lockstep camera at the plant rate.
fn rendered_plant(cfg: &str) -> Vec<String> {
    [
        "--lockstep",
        "--config",
        cfg,
        "--camera-render",
        "tag",
        "--camera-rate-hz",
        "100",
        "--image-width",
        "320",
        "--image-height",
        "240",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn vision(ns: &str, extra: &[&str]) -> Proc {
    let mut args: Vec<String> = ["--namespace", ns, "--tag-size-m", "0.2"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    args.extend(extra.iter().map(|s| s.to_string()));
    Proc::spawn("servod-vision", &args)
}

fn plant_config() -> std::path::PathBuf {
    temp_file("camera-plant.toml", "period_s = 0.01\n")
}

#[test]
fn render_detect_servo_converges_in_lockstep() {
    let mut rig = Rig::new("cam-conv");
    let cfg = plant_config();
    let stats = temp_file("camera-stats.jsonl", "");
    let _vision = vision(
        &rig.ns,
        &[
            "--tag-id",
            "0",
            "--stats-out",
            stats.to_str().expect("utf-8"),
        ],
    );
    let plant = rendered_plant(cfg.to_str().expect("utf-8"));
    let plant: Vec<&str> = plant.iter().map(String::as_str).collect();
    rig.start_plant(&plant);
    rig.start_daemon(&[
        "--lockstep",
        "--scheme",
        "classic",
        "--max-sample-age-ms",
        "2000",
    ]);
    rig.wait_ready(Duration::from_secs(20));
    rig.servoctl_json(&["gain", "1.5"]);
    let sensor = watch_sensor(&rig.ns);
    let s = rig.wait_status(
        Duration::from_secs(240),
        "convergence on detected tag corners",
        |s| f(s, "error_px") < 0.5 && s["fault_bits"] == 0,
    );
    assert!(
        f(&s, "error_px") < 0.5,
        "final error {} px",
        f(&s, "error_px")
    );
    // The samples servod used are servod-vision's: 4 detected corners, the
    // joint seq of the frame's exposure.
    let last = sensor.latest().expect("sensor samples on the bus");
    assert_eq!(last.n_points, 4, "the tag is seen");
    assert!(last.joint_seq > 0, "the frame's joint seq is carried");
    assert!(
        last.points[..4].iter().all(|p| (0.4..0.6).contains(&p.z_m)),
        "depths from the tag pose near the desired 0.5 m: {:?}",
        last.points[..4].iter().map(|p| p.z_m).collect::<Vec<_>>()
    );
    let text = std::fs::read_to_string(&stats).expect("stats file");
    let records: Vec<Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    assert!(
        records.len() > 50,
        "one record per frame: {}",
        records.len()
    );
    assert!(
        records.iter().all(|r| r["detected"] == true),
        "a noise-free render is always detected"
    );
}

#[test]
fn a_lost_tag_stops_the_arm_with_not_enough_points() {
    let mut rig = Rig::new("cam-lost");
    let cfg = plant_config();
    // The plant shows tag 0; servod-vision looks for tag 5 only.
    let _vision = vision(&rig.ns, &["--tag-id", "5"]);
    let plant = rendered_plant(cfg.to_str().expect("utf-8"));
    let plant: Vec<&str> = plant.iter().map(String::as_str).collect();
    rig.start_plant(&plant);
    rig.start_daemon(&[
        "--lockstep",
        "--scheme",
        "classic",
        "--max-sample-age-ms",
        "2000",
    ]);
    rig.wait_ready(Duration::from_secs(20));
    let commands = watch_commands(&rig.ns);
    let not_enough = u64::from(shm_types::fault::NOT_ENOUGH_POINTS);
    rig.wait_status(Duration::from_secs(60), "not-enough-points", |s| {
        s["fault_bits"]
            .as_u64()
            .is_some_and(|b| b & not_enough != 0)
    });
    std::thread::sleep(Duration::from_millis(500));
    let seen = commands.snapshot();
    assert!(seen.len() > 5, "servod answered the plant: {}", seen.len());
    assert!(
        seen.iter().all(|c| c.value.dq.iter().all(|v| *v == 0.0)),
        "no motion without the tag"
    );
    assert!(
        seen.iter().all(|c| c.value.fault != 0),
        "every command faulted"
    );
}

#[test]
fn real_time_frames_are_stamped_at_exposure_and_arrive_after_the_latency() {
    let mut rig = Rig::new("cam-rt");
    rig.start_plant(&[
        "--camera-render",
        "tag",
        "--camera-rate-hz",
        "30",
        "--camera-latency-ms",
        "15",
        "--image-width",
        "320",
        "--image-height",
        "240",
        "--start-stopped",
    ]);
    let stats = temp_file("camera-rt-stats.jsonl", "");
    let mut v = vision(
        &rig.ns,
        &[
            "--stats-out",
            stats.to_str().expect("utf-8"),
            "--max-frames",
            "30",
        ],
    );
    let status = v.wait_exit(Duration::from_secs(60));
    assert!(
        status.is_some_and(|s| s.success()),
        "servod-vision took 30 frames and exited: {}",
        v.stderr()
    );
    let records: Vec<Value> = std::fs::read_to_string(&stats)
        .expect("stats")
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    assert_eq!(records.len(), 30);
    let u = |r: &Value, k: &str| r[k].as_u64().unwrap_or(0);
    for r in &records {
        assert_eq!(r["detected"], true, "{r}");
        let latency = u(r, "frame_published_ns").saturating_sub(u(r, "exposure_ns"));
        assert!(
            latency >= 15_000_000,
            "published ≥ 15 ms after exposure: {latency} ns"
        );
        assert!(u(r, "age_ns") >= latency, "age counts from exposure");
    }
    let seqs: Vec<u64> = records.iter().map(|r| u(r, "frame_seq")).collect();
    assert!(
        seqs.windows(2).all(|w| w[1] > w[0]),
        "frames in order: {seqs:?}"
    );
    let (first, last) = (&records[0], &records[29]);
    let mean = (u(last, "exposure_ns") - u(first, "exposure_ns")) as f64
        / (u(last, "frame_seq") - u(first, "frame_seq")) as f64;
    assert!(
        (25e6..42e6).contains(&mean),
        "exposures about 33 ms apart per frame seq: {mean} ns"
    );
}
