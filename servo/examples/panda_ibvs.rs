//! A 4-point IBVS task for the Franka Panda, read from its URDF, and one
//! command of the `gpm` law (Marchand 1996: the image task, joint-limit
//! avoidance in its null space). Run: `cargo run -p servo --example panda_ibvs`.
use kinematics::nalgebra::Point3;
use kinematics::{twist, Camera, Robot, UrdfRobot, MAX_DOF};
use servo::gpm::GpmLaw;
use servo::observation::{ImagePoint, Joints, Observation};
use servo::task::{TaskBuilder, TaskConfig, TaskKind, MAX_CONSTRAINTS, MAX_TASK};
use servo::{ControlLaw, Dims, TickReport};

/// One step from the Panda's ready pose: q̇ (rad/s), the report, the task.
pub fn step() -> Result<(Vec<f64>, TickReport, TaskBuilder), Box<dyn std::error::Error>> {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf");
    let panda = UrdfRobot::from_file(urdf, "panda_link0", "panda_link8")?;
    let n = panda.dof();
    let q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    // A 10 cm square target; the camera sees it 0.6 m ahead, shifted and
    // turned, and should see it centred 0.5 m ahead (c*Mo).
    let square = [
        [-0.05, -0.05, 0.0],
        [0.05, -0.05, 0.0],
        [0.05, 0.05, 0.0],
        [-0.05, 0.05, 0.0],
    ];
    let camera = Camera::viper_default();
    let c_m_o = twist::pose([0.04, -0.03, 0.6], [0.0, 0.0, 0.3]);
    let points = square.map(|o| ImagePoint::from(camera.project_from(&c_m_o, &Point3::from(o))));
    let mut task = TaskBuilder::new(TaskConfig {
        kind: TaskKind::Ibvs,
        e_m_c: twist::pose([0.0, 0.07, 0.03], [0.0; 3]),
        cd_m_o: twist::pose([0.0, 0.0, 0.5], [0.0; 3]),
        ..TaskConfig::default()
    });
    let joints = Joints {
        q: &q,
        q_min: &panda.q_min[..n],
        q_max: &panda.q_max[..n],
    };
    task.build(
        &panda,
        &joints,
        &Observation::eye_in_hand(camera, &points, &square),
    )?;
    // Buffers sized once; `compute` allocates nothing.
    let dims = Dims {
        max_task: MAX_TASK,
        max_constraints: MAX_CONSTRAINTS,
        dof: MAX_DOF,
    };
    let mut law = GpmLaw::new(dims);
    let mut dq = vec![0.0; n];
    let report = law.compute(&task.input(0.0, 1e-3), &mut dq)?;
    Ok((dq, report, task))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (dq, report, _) = step()?;
    println!("‖e‖ = {:.4}, rank {}", report.error_norm, report.task_rank);
    println!("q̇ = {dq:.4?} rad/s");
    Ok(())
}
