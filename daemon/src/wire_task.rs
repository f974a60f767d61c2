//! The task builder fed from wire samples: the robot model a sample's code
//! names, and servo's `Joints` / `Observation` filled from the `JointState`
//! and `SensorSample` payloads (a copy of the points in use, no allocation).

use kinematics::nalgebra::Matrix3;
use kinematics::{Camera, Cartesian2d, Gantry6, PandaDh, Robot, Viper850};
use servo::observation::{ImagePoint, Joints, Observation, TaskError};
use servo::task::{TaskBuilder, TaskConfig};
use shm_types::{fault, JointState, RobotCode, SensorSample, MAX_MARKERS, MAX_POINTS};

// The payloads never carry more than the builder takes.
const _: () = assert!(MAX_POINTS <= servo::observation::MAX_POINTS);
const _: () = assert!(MAX_MARKERS <= servo::observation::MAX_MARKERS);

/// The built-in robot models a plant may report, built once, and the
/// robot the configuration names (`--robot`), loaded once at start-up.
struct Robots {
    viper: Viper850,
    gantry: Gantry6,
    planar: Cartesian2d,
    panda: PandaDh,
    configured: Option<(RobotCode, Box<dyn Robot>)>,
}

impl Robots {
    /// The model for a sample naming `code`: the configured robot when there
    /// is one (another code is a `model-mismatch`), else the built-in model
    /// of that code (a URDF code without a configured URDF is a mismatch).
    fn get(&self, code: RobotCode) -> Result<&dyn Robot, u32> {
        if let Some((want, robot)) = &self.configured {
            return if *want == code {
                Ok(robot.as_ref())
            } else {
                Err(fault::MODEL_MISMATCH)
            };
        }
        match code {
            RobotCode::ViperS850 => Ok(&self.viper),
            RobotCode::Gantry6 => Ok(&self.gantry),
            RobotCode::Cartesian2d => Ok(&self.planar),
            RobotCode::PandaDh => Ok(&self.panda),
            RobotCode::Urdf => Err(fault::MODEL_MISMATCH),
        }
    }
}

/// servo's `TaskBuilder` with the robot models and the point buffers the
/// wire samples are copied into.
pub struct WireTask {
    pub builder: TaskBuilder,
    robots: Robots,
    points: [ImagePoint; MAX_POINTS],
    markers: [ImagePoint; MAX_MARKERS],
}

impl WireTask {
    pub fn new(config: TaskConfig) -> Self {
        Self {
            builder: TaskBuilder::new(config),
            robots: Robots {
                viper: Viper850::default(),
                gantry: Gantry6::default(),
                planar: Cartesian2d::default(),
                panda: PandaDh::default(),
                configured: None,
            },
            points: [ImagePoint::default(); MAX_POINTS],
            markers: [ImagePoint::default(); MAX_MARKERS],
        }
    }

    /// Servo this robot only: a sample naming another code is a
    /// `model-mismatch`. Without it, the model follows the sample's code.
    pub fn set_robot(&mut self, code: RobotCode, robot: Box<dyn Robot>) {
        self.robots.configured = Some((code, robot));
    }

    /// The robot model for a sample naming `code` (`Err`: fault bits).
    pub fn model(&self, code: RobotCode) -> Result<&dyn Robot, u32> {
        self.robots.get(code)
    }

    /// Builds the task from validated samples, at the joint positions `q`
    /// (those of the camera sample's exposure; `joint` gives the robot and
    /// its limits). Returns fault bits when the samples cannot make a task
    /// (then nothing may be computed).
    pub fn build(
        &mut self,
        joint: &JointState,
        q: &[f64],
        sensor: &SensorSample,
    ) -> Result<(), u32> {
        let code = RobotCode::try_from(joint.robot).map_err(|_| fault::MALFORMED)?;
        let n = (joint.n_joints as usize).min(joint.q.len()).min(q.len());
        let joints = Joints {
            q: &q[..n],
            q_min: &joint.q_min[..n],
            q_max: &joint.q_max[..n],
        };
        let (points, markers) = (sensor.points(), sensor.markers());
        copy_points(points, &mut self.points);
        copy_points(markers, &mut self.markers);
        let o = &sensor.occluder;
        let m = &sensor.f_m_fc;
        let view = Observation {
            camera: intrinsics(&sensor.camera),
            points: &self.points[..points.len()],
            o_p_points_m: &sensor.o_p_points_m[..points.len()],
            c_t_o_m: sensor.c_t_o_m,
            c_thetau_o_rad: sensor.c_thetau_o_rad,
            occluder: (o.present == 1).then(|| point(&o.centre)),
            fixed_camera: intrinsics(&sensor.fixed_camera),
            f_r_fc: Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]),
            markers: &self.markers[..markers.len()],
            e_p_markers_m: &sensor.e_p_markers_m[..markers.len()],
        };
        // An unusable camera is malformed before any model question.
        if !usable(&view.camera) || (!view.markers.is_empty() && !usable(&view.fixed_camera)) {
            return Err(fault::MALFORMED);
        }
        let robot = self.robots.get(code)?;
        self.builder
            .build(robot, &joints, &view)
            .map_err(fault_bits)
    }
}

/// The fault bit telemetry reports for a task the samples cannot make.
pub fn fault_bits(e: TaskError) -> u32 {
    match e {
        TaskError::Malformed => fault::MALFORMED,
        TaskError::ModelMismatch => fault::MODEL_MISMATCH,
        TaskError::NotEnoughPoints => fault::NOT_ENOUGH_POINTS,
        TaskError::DesiredPoseInvalid => fault::DESIRED_POSE_INVALID,
    }
}

fn usable(c: &Camera) -> bool {
    c.px > 0.0 && c.py > 0.0 && c.width > 0.0 && c.height > 0.0
}

fn copy_points(from: &[shm_types::ImagePoint], to: &mut [ImagePoint]) {
    for (t, f) in to.iter_mut().zip(from) {
        *t = point(f);
    }
}

fn point(p: &shm_types::ImagePoint) -> ImagePoint {
    ImagePoint {
        x: p.x,
        y: p.y,
        u_px: p.u_px,
        v_px: p.v_px,
        z_m: p.z_m,
        visible: p.visible == 1,
    }
}

fn intrinsics(c: &shm_types::CameraIntrinsics) -> Camera {
    Camera {
        px: c.px,
        py: c.py,
        u0: c.u0,
        v0: c.v0,
        width: c.width_px,
        height: c.height_px,
    }
}
