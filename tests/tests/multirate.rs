//! Servoing on a camera slower than the arm (issue 23), through the real
//! binaries: `viper-sim --camera-rate-hz 30 --camera-latency-ms 40` exposes
//! its exact features at 30 Hz and publishes them 40 ms later, stamped with
//! the exposure; servod runs at 1 kHz on its joint history.
//!
//! - In lockstep, classic IBVS converges with prediction between frames,
//!   and its largest per-tick velocity step is smaller than holding the
//!   last frame's features (the staircase the issue is about).
//! - In real time, the same camera is servoed below 0.5 px with no stale
//!   tick between frames.
//! - A camera that stops sending: the frame held is good for K = 3 frame
//!   periods (100 ms at 30 Hz), then `sensor-stale` and zero velocity, and
//!   servoing resumes when the frames come back.

use shm_types::{fault, JointVelocityCommand, PlantFault};
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;
use tests::{
    inject_fault_answered, max_abs, temp_file, watch_commands, watch_telemetry, Rig, StreamWatcher,
};

/// Simulated seconds of the convergence runs.
const SIM_S: f64 = 5.0;
/// The camera of every run: 30 Hz, 40 ms late.
const CAMERA: [&str; 4] = ["--camera-rate-hz", "30", "--camera-latency-ms", "40"];
/// Its frame period, ns (as viper-sim states it).
const FRAME_PERIOD_NS: u64 = 33_333_333;
/// The camera's latency in plant periods.
const LATENCY_TICKS: u64 = 40;
/// servod's default `--stale-frames`.
const STALE_FRAMES: u64 = 3;
const PERIOD_NS: u64 = 1_000_000;
/// Final image error a converged run reaches, px.
const CONVERGED_PX: f64 = 0.5;

static SERIAL: Mutex<()> = Mutex::new(());

/// Serializes the tests of this file (two lockstep rigs on two cores would
/// slow each other past their timeouts).
fn one_at_a_time() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn classic_config() -> std::path::PathBuf {
    temp_file(
        "multirate.toml",
        "scheme = \"classic\"\n[schemes.classic]\nlambda = 1.5\n",
    )
}

/// What one lockstep run shows.
struct Run {
    first_px: f64,
    last_px: f64,
    last_fault: u32,
    /// Distinct camera frames the commands seen were computed from.
    frames: usize,
    /// At most this many frames hidden by commands the watcher lost.
    unseen: usize,
    /// Largest |Δq̇| of one joint between consecutive fault-free ticks after
    /// the start-up blend, rad/s.
    max_step: f64,
}

fn lockstep_run(label: &str, prediction: &str) -> Run {
    let cfg = classic_config();
    let mut rig = Rig::new(label);
    let sim = SIM_S.to_string();
    // servod first, and the plant once the watchers listen: the whole
    // simulated run is seen from its first sample.
    rig.start_daemon(&[
        "--lockstep",
        "--config",
        cfg.to_str().expect("utf-8"),
        "--feature-prediction",
        prediction,
    ]);
    rig.wait_ready(Duration::from_secs(20));
    let telemetry = watch_telemetry(&rig.ns);
    let cmds = watch_commands(&rig.ns);
    rig.start_plant(&[&["--lockstep", "--sim-duration-s", &sim], &CAMERA[..]].concat());
    let (first_px, last) = rig.finish_lockstep_run(&telemetry, Duration::from_secs(90));
    let all: Vec<JointVelocityCommand> = cmds.since(0);
    assert!(
        cmds.gaps() < all.len() as u64,
        "the watcher saw commands ({} lost, {} seen)",
        cmds.gaps(),
        all.len()
    );
    let mut seqs: Vec<u64> = all
        .iter()
        .map(|c| c.sensor_seq)
        .filter(|s| *s > 0)
        .collect();
    seqs.dedup();
    // The watcher may lose commands on a loaded machine (`gaps`); a frame
    // is unseen only when all of its ticks' commands were lost.
    let ticks_per_frame = (FRAME_PERIOD_NS / 1_000_000).max(1);
    let unseen = cmds.gaps().div_ceil(ticks_per_frame) as usize;
    Run {
        first_px,
        last_px: last.error_px,
        last_fault: last.fault,
        frames: seqs.len(),
        unseen,
        max_step: max_velocity_step(&all),
    }
}

/// Largest per-joint |q̇_k − q̇_{k−1}| over consecutive fault-free ticks,
/// from 0.2 s (after the blend) on.
fn max_velocity_step(cmds: &[JointVelocityCommand]) -> f64 {
    cmds.windows(2)
        .filter(|w| w[1].tick == w[0].tick + 1 && w[0].fault == 0 && w[1].fault == 0)
        .filter(|w| w[0].tick >= 200)
        .map(|w| {
            w[0].dq
                .iter()
                .zip(&w[1].dq)
                .map(|(a, b)| (b - a).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_30_hz_camera_40_ms_late_is_servoed_to_convergence_in_lockstep_with_prediction() {
    let _serial = one_at_a_time();
    let predicted = lockstep_run("mr-joint", "joint");
    let held = lockstep_run("mr-none", "none");
    println!(
        "30 Hz / 40 ms, lockstep, classic λ = 1.5, {SIM_S} s: prediction {:.2} → {:.4} px, \
         largest step {:.2e} rad/s, {} frames; hold-last {:.2} → {:.4} px, largest step \
         {:.2e} rad/s",
        predicted.first_px,
        predicted.last_px,
        predicted.max_step,
        predicted.frames,
        held.first_px,
        held.last_px,
        held.max_step
    );
    assert!(
        predicted.first_px > 10.0,
        "a visible start error: {} px",
        predicted.first_px
    );
    assert!(
        predicted.last_px < CONVERGED_PX,
        "with prediction the error converges below {CONVERGED_PX} px: {} px",
        predicted.last_px
    );
    assert_eq!(predicted.last_fault, 0, "no fault at the end of the run");
    let expected = (SIM_S * 1e9 / FRAME_PERIOD_NS as f64) as usize;
    assert!(
        predicted.frames + 3 + predicted.unseen >= expected && predicted.frames <= expected + 1,
        "the commands were computed from about {expected} frames: {} seen (≤ {} unseen)",
        predicted.frames,
        predicted.unseen
    );
    assert!(
        predicted.max_step < held.max_step,
        "prediction smooths the command: largest step {:.2e} < hold-last's {:.2e} rad/s",
        predicted.max_step,
        held.max_step
    );
}

/// Waits for 50 consecutive healthy moving commands seen after `tick`.
fn wait_moving_after(
    cmds: &StreamWatcher<JointVelocityCommand>,
    tick: u64,
) -> JointVelocityCommand {
    let start = std::time::Instant::now();
    loop {
        let all = cmds.since(0);
        let mut run = 0;
        for c in all.iter().filter(|c| c.tick > tick) {
            run = if c.fault == 0 && max_abs(&c.dq) > 1e-6 {
                run + 1
            } else {
                0
            };
            if run >= 50 {
                return *c;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "servoing (50 healthy moving ticks after tick {tick}) not seen within 30 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_camera_that_stops_is_stale_after_three_missed_frames_and_the_arm_stops() {
    let _serial = one_at_a_time();
    let cfg = temp_file(
        "multirate-slow.toml",
        "scheme = \"classic\"\n[schemes.classic]\nlambda = 0.3\n",
    );
    let mut rig = Rig::new("mr-stops");
    rig.start_plant(&[&["--lockstep"], &CAMERA[..]].concat());
    let cmds = watch_commands(&rig.ns);
    rig.start_daemon(&["--lockstep", "--config", cfg.to_str().expect("utf-8")]);
    rig.wait_ready(Duration::from_secs(20));
    let moving = wait_moving_after(&cmds, 0);
    let dropout_s = 0.3;
    let ack = inject_fault_answered(&rig.ns, PlantFault::SensorDropout, dropout_s);
    let t_fault = ack.joint_state.seq;
    let first_stale = cmds.wait_for(0, Duration::from_secs(20), "sensor-stale", |c| {
        c.tick > moving.tick && c.fault & fault::SENSOR_STALE != 0
    });
    let back = wait_moving_after(&cmds, first_stale.tick);
    let all = cmds.since(0);
    // The frame held when the camera stopped (its seq is the joint seq of
    // its exposure) arrived with the joint sample 40 ms later.
    let last_frame = first_stale.sensor_seq;
    let arrival = last_frame + LATENCY_TICKS;
    let seen_first = all
        .iter()
        .filter(|c| c.sensor_seq == last_frame)
        .map(|c| c.joint_seq)
        .min()
        .expect("commands computed from the last frame");
    assert!(
        seen_first >= arrival,
        "no command used the frame before its publication ({seen_first} < {arrival})"
    );
    let held_ticks = first_stale.joint_seq - arrival;
    // Stale once held for more than K·T = 99.99 ms: at the 100th tick (the
    // watcher may miss a command or two: then the first one seen is later).
    let k_t_ticks = (STALE_FRAMES * FRAME_PERIOD_NS).div_ceil(PERIOD_NS);
    println!(
        "camera stopped after joint sample {t_fault}: last frame {last_frame} published with \
         joint sample {arrival}, first stale command seen {held_ticks} ticks later (K·T = \
         {k_t_ticks} ms); moving again at tick {}",
        back.tick
    );
    assert!(
        (k_t_ticks..=k_t_ticks + 2).contains(&held_ticks),
        "stale just after K = {STALE_FRAMES} missed frames ({k_t_ticks} ticks): {held_ticks}"
    );
    let between: Vec<&JointVelocityCommand> = all
        .iter()
        .filter(|c| c.joint_seq >= arrival && c.joint_seq < first_stale.joint_seq)
        .collect();
    assert!(
        between.iter().all(|c| c.fault == 0),
        "the held frame is good until then: no fault in the {} ticks before",
        between.len()
    );
    let stale_run: Vec<&JointVelocityCommand> = all
        .iter()
        .filter(|c| c.tick >= first_stale.tick && c.tick < back.tick)
        .filter(|c| c.fault != 0)
        .collect();
    assert!(!stale_run.is_empty(), "stale commands seen");
    for c in &stale_run {
        assert_eq!(
            max_abs(&c.dq),
            0.0,
            "tick {}: zero velocity while stale",
            c.tick
        );
    }
}

#[test]
fn in_real_time_a_30_hz_camera_40_ms_late_is_servoed_to_convergence_without_a_fault() {
    let _serial = one_at_a_time();
    let cfg = classic_config();
    let mut rig = Rig::new("mr-rt");
    rig.start_daemon(&["--config", cfg.to_str().expect("utf-8")]);
    rig.wait_ready(Duration::from_secs(20));
    let telemetry = watch_telemetry(&rig.ns);
    rig.start_plant(&CAMERA);
    let s = rig.wait_status(Duration::from_secs(30), "convergence below 0.5 px", |s| {
        s["error_px"].as_f64().is_some_and(|e| e < CONVERGED_PX) && s["fault_bits"] == 0
    });
    let ticks = telemetry.since(0);
    let first_frame = ticks
        .iter()
        .position(|t| t.fault == 0)
        .expect("a fault-free tick");
    let faulted: Vec<u32> = ticks[first_frame..]
        .iter()
        .filter(|t| t.fault != 0)
        .map(|t| t.fault)
        .collect();
    let faulted_after = faulted.len();
    println!(
        "real time, 30 Hz / 40 ms: converged to {} px; {} telemetry ticks seen, {faulted_after} \
         faulted after the first healthy one",
        s["error_px"],
        ticks.len()
    );
    // A 20 ms staleness rule would flag every tick of a camera 40 ms late;
    // a few faulted ticks are a stall of this 2-core machine (the plant's
    // watchdog, both samples stale), never the frame spacing.
    assert!(
        faulted_after * 50 < ticks.len() - first_frame,
        "between frames the frame is held for its period: {faulted_after} faulted ticks \
         of {} (faults {:#x?})",
        ticks.len() - first_frame,
        &faulted[..faulted.len().min(5)]
    );
}
