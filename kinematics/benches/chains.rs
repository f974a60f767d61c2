//! divan benchmarks of forward kinematics and Jacobians: the URDF chains
//! (Panda, UR5, the Viper URDF) beside the hand-written Viper s850 model.
//!
//! `cargo bench -p kinematics --bench chains`.

use divan::{black_box, Bencher};
use kinematics::{Robot, UrdfRobot, Viper850, MAX_DOF};

fn main() {
    divan::main();
}

/// Models by label: the built-in Viper850 and three shipped URDFs.
const MODELS: [&str; 4] = [
    "builtin-viper850",
    "urdf-viper850",
    "urdf-ur5",
    "urdf-panda",
];

fn model(label: &str) -> Box<dyn Robot> {
    let urdf = |file: &str, base: &str, tip: &str| -> Box<dyn Robot> {
        let path = format!("{}/../robots/{file}", env!("CARGO_MANIFEST_DIR"));
        Box::new(UrdfRobot::from_file(path, base, tip).expect("shipped URDF"))
    };
    match label {
        "builtin-viper850" => Box::new(Viper850::default()),
        "urdf-viper850" => urdf("viper850/viper850.urdf", "base_link", "flange"),
        "urdf-ur5" => urdf("ur5/ur5.urdf", "base_link", "tool0"),
        _ => urdf("panda/panda.urdf", "panda_link0", "panda_link8"),
    }
}

/// Mid-range configuration.
fn q_mid(robot: &dyn Robot) -> [f64; MAX_DOF] {
    let (lo, hi) = (robot.q_min(), robot.q_max());
    std::array::from_fn(|i| 0.5 * (lo[i] + hi[i]))
}

#[divan::bench(args = MODELS)]
fn f_m_e(bencher: Bencher, label: &str) {
    let robot = model(label);
    let q = q_mid(robot.as_ref());
    bencher.bench_local(|| black_box(robot.f_m_e(black_box(&q))));
}

#[divan::bench(args = MODELS)]
fn f_j_e(bencher: Bencher, label: &str) {
    let robot = model(label);
    let q = q_mid(robot.as_ref());
    bencher.bench_local(|| black_box(robot.f_j_e(black_box(&q))));
}

#[divan::bench(args = MODELS)]
fn e_j_e(bencher: Bencher, label: &str) {
    let robot = model(label);
    let q = q_mid(robot.as_ref());
    bencher.bench_local(|| black_box(robot.e_j_e(black_box(&q))));
}
