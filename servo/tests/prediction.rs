//! Prediction between frames (`servo::prediction`): a task built at the
//! joint state of an exposure and advanced to a later joint state gives
//! features close to those a camera would see there, much closer than the
//! held frame.

use kinematics::nalgebra::{Isometry3, Point3};
use kinematics::{twist, Camera, PandaDh, Robot, MAX_DOF};
use servo::observation::{ImagePoint, Joints, Observation};
use servo::prediction::FeaturePrediction;
use servo::task::{TaskBuilder, TaskConfig, TaskKind};

const SQUARE: [[f64; 3]; 4] = [
    [-0.05, -0.05, 0.0],
    [0.05, -0.05, 0.0],
    [0.05, 0.05, 0.0],
    [-0.05, 0.05, 0.0],
];
const READY: [f64; MAX_DOF] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

fn e_m_c() -> Isometry3<f64> {
    twist::pose([0.0, 0.07, 0.03], [0.0; 3])
}

fn builder() -> TaskBuilder {
    TaskBuilder::new(TaskConfig {
        kind: TaskKind::Ibvs,
        e_m_c: e_m_c(),
        cd_m_o: twist::pose([0.0, 0.0, 0.5], [0.0; 3]),
        ..TaskConfig::default()
    })
}

/// The task as the camera sees a target fixed in the base frame (`f_m_o`)
/// with the arm at `q`.
fn build_at(task: &mut TaskBuilder, robot: &PandaDh, f_m_o: &Isometry3<f64>, q: &[f64; MAX_DOF]) {
    let camera = Camera::viper_default();
    let c_m_o = (robot.f_m_e(q) * e_m_c()).inverse() * f_m_o;
    let points = SQUARE.map(|o| ImagePoint::from(camera.project_from(&c_m_o, &Point3::from(o))));
    let n = robot.dof();
    let (q_min, q_max) = (robot.q_min(), robot.q_max());
    let joints = Joints {
        q: &q[..n],
        q_min: &q_min[..n],
        q_max: &q_max[..n],
    };
    task.build(
        robot,
        &joints,
        &Observation::eye_in_hand(camera, &points, &SQUARE),
    )
    .expect("the target is in view");
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn predicted_features_of_a_moved_camera_are_ten_times_closer_to_the_exact_ones_than_the_held_frame()
{
    let robot = PandaDh::default();
    let f_m_o = robot.f_m_e(&READY) * e_m_c() * twist::pose([0.04, -0.03, 0.6], [0.0, 0.0, 0.3]);
    // 40 ms at up to 0.3 rad/s per joint: the motion during a camera's latency.
    let mut q_now = READY;
    for (i, dq) in [0.3, -0.2, 0.25, 0.3, -0.3, 0.2, 0.3].iter().enumerate() {
        q_now[i] += dq * 0.04;
    }
    let mut exact = builder();
    build_at(&mut exact, &robot, &f_m_o, &q_now);
    let mut held = builder();
    build_at(&mut held, &robot, &f_m_o, &READY);
    held.advance_to(&q_now[..7], FeaturePrediction::None);
    let mut predicted = builder();
    build_at(&mut predicted, &robot, &f_m_o, &READY);
    predicted.advance_to(&q_now[..7], FeaturePrediction::Joint);
    let e = |t: &TaskBuilder| t.input(0.0, 1e-3).task.e.to_vec();
    let hold_err = distance(&e(&held), &e(&exact));
    let pred_err = distance(&e(&predicted), &e(&exact));
    assert!(
        hold_err > 1e-3,
        "the camera moved visibly: ‖Δs‖ = {hold_err}"
    );
    assert!(
        pred_err < 0.1 * hold_err,
        "prediction error {pred_err:.2e} must be ≪ hold-last error {hold_err:.2e}"
    );
    let px = |t: &TaskBuilder| t.points_px[0];
    let px_err = distance(&px(&predicted), &px(&exact));
    assert!(
        px_err < 1.0,
        "telemetry's predicted pixels within 1 px: {px_err}"
    );
    assert_eq!(
        held.input(0.0, 1e-3).robot.q,
        &q_now[..7],
        "the robot state is the current one in either mode"
    );
}

#[test]
fn no_motion_since_the_exposure_predicts_exactly_the_frame() {
    let robot = PandaDh::default();
    let f_m_o = robot.f_m_e(&READY) * e_m_c() * twist::pose([0.0, 0.0, 0.6], [0.0; 3]);
    let mut a = builder();
    build_at(&mut a, &robot, &f_m_o, &READY);
    let before = a.input(0.0, 1e-3).task.e.to_vec();
    a.advance_to(&READY[..7], FeaturePrediction::Joint);
    assert_eq!(
        a.input(0.0, 1e-3).task.e,
        &before[..],
        "Δq = 0: s unchanged"
    );
}
