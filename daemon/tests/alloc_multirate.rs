//! The tick allocates nothing with a camera at its own rate: features at
//! 30 Hz published 40 ms after their exposure (stamped with it), joints at
//! 1 kHz, prediction and command shaping on, every tick after the first
//! frame fault-free.
//! Both pairings are exercised: by `joint_seq` (a plant's camera) and by
//! interpolating the joint history at the stamp (`joint_seq` = 0, a camera
//! process of its own, exposures between two joint samples).
//!
//! One `#[test]` only: the counter is global.

use daemon::controller::{Controller, ControllerConfig};
use servo::prediction::FeaturePrediction;
use servo::shaping::ShapingLimits;
use servo::task::TaskConfig;
use shm_types::SensorSample;
use sim_plant::frames::FrameTiming;
use sim_plant::{Plant, PlantConfig, Stamp};

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

const LATENCY_TICKS: u64 = 40;

/// Runs `ticks` closed-loop real-time ticks; returns (allocations, fault
/// ticks after the first frame, frames received).
fn run(separate_camera: bool, ticks: u64) -> (u64, u64, u64) {
    let cfg = ControllerConfig {
        initial_scheme: "classic".into(),
        prediction: FeaturePrediction::Joint,
        shaping: Some(ShapingLimits::franka(0.5)),
        ..ControllerConfig::default()
    };
    let mut ctl = Controller::new(cfg, TaskConfig::default()).expect("controller");
    ctl.warm_up();
    let mut plant = Plant::new(PlantConfig::default()).expect("plant");
    plant.set_frame_timing(Some(FrameTiming::new(30.0, 40.0).expect("timing")));
    let mut held: Option<SensorSample> = None;
    let (mut allocs, mut faults, mut frames) = (0, 0, 0);
    for k in 0..ticks {
        let seq = k + 1;
        let stamp_ns = 1_000_000_000 + k * 1_000_000;
        let out = plant.sample(Stamp { seq, stamp_ns });
        if let Some(mut s) = out.sensor {
            assert!(
                stamp_ns - s.stamp_ns >= LATENCY_TICKS * 1_000_000,
                "the frame is stamped with its exposure, 40 ms ago"
            );
            if separate_camera {
                s.joint_seq = 0;
                s.stamp_ns += 300_000;
            }
            held = Some(s);
            frames += 1;
        }
        let now_ns = stamp_ns + 200_000;
        let before = alloc_counter::allocations();
        let cmd = *ctl.step(now_ns, out.joint.as_ref(), held.as_ref());
        allocs += alloc_counter::allocations() - before;
        if k > LATENCY_TICKS && ctl.fault() != 0 {
            faults += 1;
        }
        plant.step(Some(&cmd), 1e-3);
    }
    (allocs, faults, frames)
}

#[test]
fn a_30_hz_camera_40_ms_late_with_prediction_ticks_without_allocating_and_without_faults() {
    assert!(
        alloc_counter::counted(|| drop(std::hint::black_box(vec![0_u8; 16]))) > 0,
        "the counting allocator is installed"
    );
    for separate in [false, true] {
        let (allocs, faults, frames) = run(separate, 3000);
        println!("separate camera {separate}: {allocs} allocations, {faults} fault ticks, {frames} frames in 3000 ticks");
        assert!(frames >= 85, "about 30 frames per second arrived: {frames}");
        assert_eq!(faults, 0, "separate camera {separate}: every tick computed");
        assert_eq!(
            allocs, 0,
            "separate camera {separate}: {allocs} allocations"
        );
    }
}
