//! divan benchmarks of the per-tick cost of a camera slower than the loop
//! (issue 23), beside the cost of building the task:
//!
//! - `build`: the task from a joint and a camera sample (L, J at q_exp);
//! - `advance_none`: latency compensation only (the robot state of now);
//! - `advance_joint`: prediction, s + L_s cVe eJe (q − q_exp), every
//!   feature with a Jacobian moved;
//! - `history_at`: q at an exposure stamp, interpolated in the 512-sample
//!   joint history (a camera process of its own).
//!
//! Tasks: the 4-point IBVS with visibility constraints (8 + 6 + 8 rows)
//! and the 12-point grid with the eye-to-hand camera. `cargo bench -p
//! daemon --bench prediction`.

use daemon::wire_task::WireTask;
use divan::{black_box, Bencher};
use servo::history::JointHistory;
use servo::prediction::FeaturePrediction;
use servo::task::TaskConfig;
use shm_types::{JointState, SensorSample};
use sim_plant::{Plant, PlantConfig, Stamp, TargetLayout};

fn main() {
    divan::main();
}

const TASKS: [&str; 2] = ["4pt", "12pt+eye-to-hand"];

/// A plant's samples of one instant for the named task shape.
fn samples(task: &str) -> (JointState, SensorSample) {
    let mut cfg = PlantConfig::default();
    if task != "4pt" {
        cfg.target.layout = TargetLayout::Grid;
        cfg.target.rows = 3;
        cfg.target.cols = 4;
        cfg.fixed_camera.enabled = true;
    }
    let mut plant = Plant::new(cfg).expect("plant");
    let out = plant.sample(Stamp {
        seq: 1,
        stamp_ns: 1_000_000_000,
    });
    (out.joint.expect("joint"), out.sensor.expect("sensor"))
}

fn built(task: &str) -> (WireTask, JointState) {
    let (j, s) = samples(task);
    let mut t = WireTask::new(TaskConfig::default());
    t.build(&j, &j.q, &s).expect("a task");
    (t, j)
}

/// Two joint states 40 ms of motion apart, alternated so that Δq ≠ 0.
fn moved(j: &JointState) -> [[f64; 7]; 2] {
    let mut b = j.q;
    for (i, v) in b.iter_mut().enumerate() {
        *v += 0.01 * (i as f64 + 1.0);
    }
    [j.q, b]
}

#[divan::bench(args = TASKS)]
fn build(bencher: Bencher, task: &str) {
    let (j, s) = samples(task);
    let mut t = WireTask::new(TaskConfig::default());
    bencher.bench_local(|| black_box(t.build(black_box(&j), &j.q, black_box(&s))).is_ok());
}

fn advance(bencher: Bencher, task: &str, how: FeaturePrediction) {
    let (mut t, j) = built(task);
    let q = moved(&j);
    let n = t.builder.dof();
    let mut k = 0;
    bencher.bench_local(|| {
        k ^= 1;
        t.builder.advance_to(black_box(&q[k][..n]), how);
    });
}

#[divan::bench(args = TASKS)]
fn advance_none(bencher: Bencher, task: &str) {
    advance(bencher, task, FeaturePrediction::None);
}

#[divan::bench(args = TASKS)]
fn advance_joint(bencher: Bencher, task: &str) {
    advance(bencher, task, FeaturePrediction::Joint);
}

#[divan::bench]
fn history_at(bencher: Bencher) {
    let mut h = JointHistory::new();
    for k in 0..1000u64 {
        h.push(k + 1, k * 1_000_000, &[k as f64 * 1e-3; 6]);
    }
    let mut q = [0.0; 6];
    bencher.bench_local(|| black_box(h.at(black_box(960_300_000), &mut q)).is_ok());
}
