//! What the task builder reads each tick: the joint positions and what the
//! cameras see, in servo's own types. servod's daemon fills them from its
//! wire payloads; another loop fills them from its own drivers.

use kinematics::nalgebra::Matrix3;
use kinematics::{Camera, ProjectedPoint};

/// Largest number of target points the builder takes (2 task rows each).
pub const MAX_POINTS: usize = 16;

/// Largest number of end-effector markers the eye-to-hand camera may see.
pub const MAX_MARKERS: usize = 32;

/// The joints at this tick (n values each, n ≤ `kinematics::MAX_DOF`).
#[derive(Debug, Clone, Copy)]
pub struct Joints<'a> {
    /// Joint positions, rad or m.
    pub q: &'a [f64],
    /// Lower and upper joint limits.
    pub q_min: &'a [f64],
    pub q_max: &'a [f64],
}

/// One observed point: normalized and pixel coordinates, depth, visibility.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImagePoint {
    /// Normalized image coordinates x = X/Z, y = Y/Z.
    pub x: f64,
    pub y: f64,
    /// Pixel coordinates.
    pub u_px: f64,
    pub v_px: f64,
    /// Depth Z in the camera frame, m.
    pub z_m: f64,
    /// Inside the image and in front of the camera.
    pub visible: bool,
}

impl From<ProjectedPoint> for ImagePoint {
    fn from(p: ProjectedPoint) -> Self {
        Self {
            x: p.x,
            y: p.y,
            u_px: p.u,
            v_px: p.v,
            z_m: p.z,
            visible: p.visible,
        }
    }
}

/// What the cameras see at this tick.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Eye-in-hand camera intrinsics.
    pub camera: Camera,
    /// Target points seen by the eye-in-hand camera (≤ `MAX_POINTS`).
    pub points: &'a [ImagePoint],
    /// The target model: each point in the object frame, m (as many as
    /// `points`), so desired features follow from a desired pose c*Mo.
    pub o_p_points_m: &'a [[f64; 3]],
    /// Target pose in the camera frame (PBVS): translation, m, and θu, rad.
    pub c_t_o_m: [f64; 3],
    pub c_thetau_o_rad: [f64; 3],
    /// Centre of an occluding object, when the scene has one.
    pub occluder: Option<ImagePoint>,
    /// Eye-to-hand camera intrinsics (read only when `markers` is not empty).
    pub fixed_camera: Camera,
    /// Rotation of the eye-to-hand camera in the robot base frame, fRfc.
    pub f_r_fc: Matrix3<f64>,
    /// End-effector markers seen by the eye-to-hand camera (≤ `MAX_MARKERS`).
    pub markers: &'a [ImagePoint],
    /// Marker positions in the end-effector frame, m (as many as `markers`).
    pub e_p_markers_m: &'a [[f64; 3]],
}

impl<'a> Observation<'a> {
    /// The target points of the eye-in-hand camera and their model, nothing
    /// else (no pose measurement, occluder or eye-to-hand markers).
    pub fn eye_in_hand(
        camera: Camera,
        points: &'a [ImagePoint],
        o_p_points_m: &'a [[f64; 3]],
    ) -> Self {
        Self {
            camera,
            points,
            o_p_points_m,
            c_t_o_m: [0.0; 3],
            c_thetau_o_rad: [0.0; 3],
            occluder: None,
            fixed_camera: camera,
            f_r_fc: Matrix3::identity(),
            markers: &[],
            e_p_markers_m: &[],
        }
    }

    /// Number of visible target points.
    pub fn visible_points(&self) -> usize {
        self.points.iter().filter(|p| p.visible).count()
    }
}

/// Why the samples of a tick make no task (then nothing may be computed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TaskError {
    /// Counts beyond capacity, slices of unequal lengths, or a camera that
    /// cannot project (non-positive focal length or image size).
    #[error("malformed samples (counts, lengths or camera intrinsics)")]
    Malformed,
    /// The robot model has another number of joints than the samples.
    #[error("the robot model does not match the joint samples")]
    ModelMismatch,
    /// Fewer visible points than the task needs, or a point behind the camera.
    #[error("not enough usable points")]
    NotEnoughPoints,
    /// The desired pose puts a target point behind the camera.
    #[error("the desired pose puts a point behind the camera")]
    DesiredPoseInvalid,
}
