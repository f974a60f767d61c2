//! What Foxglove's 3D and Image panels draw, as Foxglove's well-known
//! schemas in their JSON form (<https://docs.foxglove.dev/docs/visualization/message-schemas>):
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/servod/tf` | `foxglove.FrameTransforms` | `world` → `link1` … `link<dof>` → `flange` → `camera` → `target` |
//! | `/servod/scene` | `foxglove.SceneUpdate` | the arm's link bodies `link0` …, the target's points, the occluder, the camera frustum |
//! | `/servod/camera/calibration` | `foxglove.CameraCalibration` | the camera's pinhole model (frame `camera`) |
//! | `/servod/camera/annotations` | `foxglove.ImageAnnotations` | current (green) and desired (red) image points, and the error between them |
//!
//! Link frames come from `kinematics::Robot::link_frames` of the robot
//! servod runs (`RobotModels`: the configured one, a URDF arm included, or
//! the built-in model the joint samples name), the camera from eMc, the
//! target from the sensor's cMo. Timestamps are wall clock.

use crate::names::robot_name;
use crate::schema::{
    self, array, boolean, enumeration, number, numbers, object, root, string, unsigned,
};
use kinematics::nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use kinematics::twist::pose;
use kinematics::{Cartesian2d, Gantry6, PandaDh, Robot, Viper850, MAX_DOF, MAX_LINK_FRAMES};
use serde::Serialize;
use serde_json::Value;
use shm_types::{CameraIntrinsics, JointState, RobotCode, SensorSample, Telemetry};

pub mod topic {
    pub const TF: &str = "/servod/tf";
    pub const SCENE: &str = "/servod/scene";
    pub const CALIBRATION: &str = "/servod/camera/calibration";
    pub const ANNOTATIONS: &str = "/servod/camera/annotations";
}

/// The fixed frame of the arm's base.
pub const WORLD: &str = "world";
pub const FLANGE: &str = "flange";
pub const CAMERA: &str = "camera";
pub const TARGET: &str = "target";

/// A robot given to the view (`--robot`, the `robot` key of servod's
/// configuration), with the wire code its plant publishes.
pub struct ConfiguredArm {
    pub code: RobotCode,
    pub robot: Box<dyn Robot>,
    /// How the robot was named, for messages (`urdf:panda.urdf (panda_link0 → panda_link8)`).
    pub label: String,
}

impl ConfiguredArm {
    /// `label` from the robot spec and its links, as servod's flags name them.
    pub fn new(
        code: RobotCode,
        robot: Box<dyn Robot>,
        spec: &str,
        base: Option<&str>,
        tip: Option<&str>,
    ) -> Self {
        let label = match (base, tip) {
            (Some(b), Some(t)) => format!("{spec} ({b} → {t}, {} joints)", robot.dof()),
            _ => format!("{spec} ({} joints)", robot.dof()),
        };
        Self { code, robot, label }
    }
}

/// Why no arm is drawn for a joint sample.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArmMismatch {
    #[error("no joint sample yet: the robot is not known")]
    NoJointSample,
    #[error("the plant reports robot code {0}, which names no robot")]
    UnknownCode(u32),
    #[error(
        "the plant reports a URDF robot, but no urdf:FILE robot was given: \
         the 3D view cannot know its links"
    )]
    UrdfNotGiven,
    #[error("the plant reports robot {reported}, but the 3D view was given {given}")]
    Robot {
        reported: &'static str,
        given: String,
    },
    #[error("the plant reports {reported} joints, but {given} has {dof}")]
    Joints {
        reported: u32,
        given: String,
        dof: usize,
    },
}

/// The arm the 3D view draws, chosen as servod chooses the model it servoes:
/// the configured robot when there is one, else the built-in model a joint
/// sample names. A sample of another robot or another number of joints is
/// an [`ArmMismatch`]: no arm rather than a wrong one.
#[derive(Default)]
pub struct RobotModels {
    viper: Viper850,
    gantry: Gantry6,
    planar: Cartesian2d,
    panda: PandaDh,
    configured: Option<ConfiguredArm>,
}

impl core::fmt::Debug for RobotModels {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match &self.configured {
            Some(c) => write!(f, "RobotModels({})", c.label),
            None => f.write_str("RobotModels(built-in, by joint sample)"),
        }
    }
}

impl RobotModels {
    /// The models with `configured` given (`None`: by joint sample).
    pub fn new(configured: Option<ConfiguredArm>) -> Self {
        Self {
            configured,
            ..Self::default()
        }
    }

    /// The robot given, if any.
    pub fn configured(&self) -> Option<&ConfiguredArm> {
        self.configured.as_ref()
    }

    /// The model to draw for the plant's joint sample `joint`.
    pub fn for_sample(&self, joint: Option<&JointState>) -> Result<&dyn Robot, ArmMismatch> {
        let Some(j) = joint else {
            return match &self.configured {
                Some(c) => Ok(c.robot.as_ref()),
                None => Err(ArmMismatch::NoJointSample),
            };
        };
        let code = RobotCode::try_from(j.robot).map_err(|_| ArmMismatch::UnknownCode(j.robot))?;
        let (robot, given): (&dyn Robot, String) = match &self.configured {
            Some(c) if c.code == code => (c.robot.as_ref(), c.label.clone()),
            Some(c) => {
                return Err(ArmMismatch::Robot {
                    reported: robot_name(j.robot),
                    given: c.label.clone(),
                })
            }
            None => match code {
                RobotCode::ViperS850 => (&self.viper, "viper850".into()),
                RobotCode::Gantry6 => (&self.gantry, "gantry6".into()),
                RobotCode::Cartesian2d => (&self.planar, "cartesian2d".into()),
                RobotCode::PandaDh => (&self.panda, "panda_dh".into()),
                RobotCode::Urdf => return Err(ArmMismatch::UrdfNotGiven),
            },
        };
        if j.n_joints as usize != robot.dof() {
            return Err(ArmMismatch::Joints {
                reported: j.n_joints,
                given,
                dof: robot.dof(),
            });
        }
        Ok(robot)
    }
}

// ---------------------------------------------------------------- primitives

/// `foxglove` time: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: (ns / 1_000_000_000).min(u32::MAX as u64) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3Json {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<Vector3<f64>> for Vector3Json {
    fn from(v: Vector3<f64>) -> Self {
        Self {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QuaternionJson {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseJson {
    pub position: Vector3Json,
    pub orientation: QuaternionJson,
}

impl From<&Isometry3<f64>> for PoseJson {
    fn from(m: &Isometry3<f64>) -> Self {
        let q = m.rotation.quaternion();
        Self {
            position: m.translation.vector.into(),
            orientation: QuaternionJson {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

const ARM: Color = rgba(0.85, 0.55, 0.1, 1.0);
const JOINT: Color = rgba(0.3, 0.3, 0.3, 1.0);
const VISIBLE: Color = rgba(0.1, 0.8, 0.2, 1.0);
const HIDDEN: Color = rgba(0.6, 0.6, 0.6, 0.6);
const OCCLUDER: Color = rgba(0.8, 0.1, 0.1, 0.5);
const FRUSTUM: Color = rgba(0.2, 0.4, 1.0, 1.0);
const CURRENT: Color = rgba(0.1, 0.9, 0.2, 1.0);
const DESIRED: Color = rgba(1.0, 0.2, 0.2, 1.0);
const ERROR: Color = rgba(1.0, 0.9, 0.2, 1.0);

// ---------------------------------------------------------------- transforms

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3Json,
    pub rotation: QuaternionJson,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransforms {
    pub transforms: Vec<FrameTransform>,
}

/// The arm's frames in the base frame (base first, flange last).
pub fn link_frames(robot: &dyn Robot, q: &[f64; MAX_DOF]) -> Vec<Isometry3<f64>> {
    let mut frames = [Isometry3::identity(); MAX_LINK_FRAMES];
    let n = robot.link_frames(q, &mut frames);
    frames[..n].to_vec()
}

/// Name of frame `i` of `n` link frames: `world`, `link1`…, `flange`.
pub fn link_frame_name(i: usize, n: usize) -> String {
    match i {
        0 => WORLD.into(),
        i if i + 1 == n => FLANGE.into(),
        i => format!("link{i}"),
    }
}

/// Pose of the target in the camera frame, cMo, from the sensor sample.
pub fn c_m_o(s: &SensorSample) -> Isometry3<f64> {
    pose(s.c_t_o_m, s.c_thetau_o_rad)
}

fn transform(time: Time, parent: String, child: String, m: &Isometry3<f64>) -> FrameTransform {
    let p = PoseJson::from(m);
    FrameTransform {
        timestamp: time,
        parent_frame_id: parent,
        child_frame_id: child,
        translation: p.position,
        rotation: p.orientation,
    }
}

impl FrameTransforms {
    /// The chain `world` → links → `flange` → `camera` (eMc) → `target`
    /// (cMo, when a sensor sample is known).
    pub fn new(
        robot: &dyn Robot,
        q: &[f64; MAX_DOF],
        e_m_c: &Isometry3<f64>,
        sensor: Option<&SensorSample>,
        wall_ns: u64,
    ) -> Self {
        let time = Time::from_ns(wall_ns);
        let frames = link_frames(robot, q);
        let n = frames.len();
        let mut transforms: Vec<FrameTransform> = (1..n)
            .map(|i| {
                let rel = frames[i - 1].inverse() * frames[i];
                transform(time, link_frame_name(i - 1, n), link_frame_name(i, n), &rel)
            })
            .collect();
        transforms.push(transform(time, FLANGE.into(), CAMERA.into(), e_m_c));
        if let Some(s) = sensor {
            transforms.push(transform(time, CAMERA.into(), TARGET.into(), &c_m_o(s)));
        }
        Self { transforms }
    }
}

// ---------------------------------------------------------------- scene

/// `foxglove.Duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Duration {
    pub sec: i32,
    pub nsec: u32,
}

/// `foxglove.SpherePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpherePrimitive {
    pub pose: PoseJson,
    pub size: Vector3Json,
    pub color: Color,
}

/// `foxglove.CylinderPrimitive`: axis along z of `pose`, centred on it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CylinderPrimitive {
    pub pose: PoseJson,
    /// Diameters along x and y, height along z, m.
    pub size: Vector3Json,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `foxglove.LinePrimitive` (`type`: 0 strip, 1 loop, 2 list).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub kind: u32,
    pub pose: PoseJson,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3Json>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

pub const LINE_STRIP: u32 = 0;
pub const LINE_LIST: u32 = 2;

/// `foxglove.SceneEntity` (only the primitives servod draws; the other
/// arrays of the schema are empty).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    pub lifetime: Duration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValue>,
    pub arrows: Vec<Value>,
    pub cubes: Vec<Value>,
    pub spheres: Vec<SpherePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<Value>,
    pub texts: Vec<Value>,
    pub models: Vec<Value>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// `foxglove.SceneEntityDeletion` (`type` 0: the entity `id`, 1: all).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub kind: u32,
    pub id: String,
}

pub const DELETE_MATCHING_ID: u32 = 0;
pub const DELETE_ALL: u32 = 1;

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

fn entity(time: Time, frame: &str, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: time,
        frame_id: frame.into(),
        id: id.into(),
        lifetime: Duration { sec: 0, nsec: 0 },
        frame_locked: true,
        metadata: Vec::new(),
        arrows: Vec::new(),
        cubes: Vec::new(),
        spheres: Vec::new(),
        cylinders: Vec::new(),
        lines: Vec::new(),
        triangles: Vec::new(),
        texts: Vec::new(),
        models: Vec::new(),
    }
}

fn sphere(at: Vector3<f64>, diameter: f64, color: Color) -> SpherePrimitive {
    SpherePrimitive {
        pose: PoseJson::from(&Isometry3::translation(at.x, at.y, at.z)),
        size: Vector3Json {
            x: diameter,
            y: diameter,
            z: diameter,
        },
        color,
    }
}

fn line(kind: u32, thickness: f64, points: Vec<Vector3Json>, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind,
        pose: PoseJson::from(&Isometry3::identity()),
        thickness,
        scale_invariant: false,
        points,
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// Depth at which the frustum is drawn, m.
const FRUSTUM_DEPTH_M: f64 = 0.2;

/// Corners of the image at depth `z` in the camera frame.
fn image_corners(c: &CameraIntrinsics, z: f64) -> [Vector3<f64>; 4] {
    let at = |u: f64, v: f64| Vector3::new((u - c.u0) / c.px * z, (v - c.v0) / c.py * z, z);
    [
        at(0.0, 0.0),
        at(c.width_px, 0.0),
        at(c.width_px, c.height_px),
        at(0.0, c.height_px),
    ]
}

/// Diameter of the drawn links and joints, m.
const LINK_DIAMETER_M: f64 = 0.05;
const JOINT_DIAMETER_M: f64 = 0.07;
/// Shorter links (frames at one origin, as URDF joints often are) get no cylinder.
const MIN_LINK_M: f64 = 1e-3;

/// A cylinder from the origin to `to` (both in the entity's frame).
fn cylinder_to(to: &Vector3<f64>, diameter: f64, color: Color) -> CylinderPrimitive {
    let length = to.norm();
    // The cylinder's axis is z: turn z onto `to` (half a turn about x when opposite).
    let rotation = UnitQuaternion::rotation_between(&Vector3::z(), to).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::PI)
    });
    let centre = to * 0.5;
    let pose = Isometry3::from_parts(Translation3::from(centre), rotation);
    CylinderPrimitive {
        pose: PoseJson::from(&pose),
        size: Vector3Json {
            x: diameter,
            y: diameter,
            z: length,
        },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

/// Id of the scene entity of the link body that starts at frame `i`.
pub fn link_entity_id(i: usize) -> String {
    format!("link{i}")
}

/// The arm's link bodies, one entity per body: body i, in frame i
/// (`frames[i]`, base first), is a joint sphere at its origin and a
/// cylinder to the origin of frame i + 1; the last ends at the flange.
/// `frames.len() - 1` entities.
pub fn arm_entities(time: Time, frames: &[Isometry3<f64>]) -> Vec<SceneEntity> {
    let n = frames.len();
    (0..n.saturating_sub(1))
        .map(|i| {
            let mut body = entity(time, &link_frame_name(i, n), &link_entity_id(i));
            let to = (frames[i].inverse() * frames[i + 1]).translation.vector;
            body.spheres
                .push(sphere(Vector3::zeros(), JOINT_DIAMETER_M, JOINT));
            if to.norm() >= MIN_LINK_M {
                body.cylinders.push(cylinder_to(&to, LINK_DIAMETER_M, ARM));
            }
            if i + 2 == n {
                body.spheres.push(sphere(to, 0.6 * JOINT_DIAMETER_M, JOINT));
            }
            body
        })
        .collect()
}

impl SceneUpdate {
    /// The arm's link bodies (`arm_entities`, none without a robot), the
    /// target points (green visible, grey hidden), the occluder and the
    /// camera frustum. Every update first deletes all older entities, so
    /// that an occluder gone or an arm changed leaves nothing behind.
    pub fn new(
        robot: Option<&dyn Robot>,
        q: &[f64; MAX_DOF],
        sensor: Option<&SensorSample>,
        wall_ns: u64,
    ) -> Self {
        let time = Time::from_ns(wall_ns);
        let mut entities = robot
            .map(|r| arm_entities(time, &link_frames(r, q)))
            .unwrap_or_default();
        if let Some(s) = sensor {
            let mut target = entity(time, TARGET, "target");
            target.spheres = s
                .o_p_points_m
                .iter()
                .zip(s.points())
                .map(|(p, seen)| {
                    let color = if seen.visible == 1 { VISIBLE } else { HIDDEN };
                    sphere(Vector3::from(*p), 0.015, color)
                })
                .collect();
            entities.push(target);
            let o = &s.occluder;
            if o.present == 1 {
                let mut occluder = entity(time, CAMERA, "occluder");
                let c = &o.centre;
                let centre = Vector3::new(c.x * c.z_m, c.y * c.z_m, c.z_m);
                occluder
                    .spheres
                    .push(sphere(centre, 2.0 * o.radius_m, OCCLUDER));
                entities.push(occluder);
            }
            if s.camera.px > 0.0 && s.camera.py > 0.0 {
                let mut frustum = entity(time, CAMERA, "frustum");
                let k = image_corners(&s.camera, FRUSTUM_DEPTH_M);
                let o = Vector3::zeros();
                let segments = [
                    (o, k[0]),
                    (o, k[1]),
                    (o, k[2]),
                    (o, k[3]),
                    (k[0], k[1]),
                    (k[1], k[2]),
                    (k[2], k[3]),
                    (k[3], k[0]),
                ];
                let points = segments
                    .iter()
                    .flat_map(|(a, b)| [(*a).into(), (*b).into()])
                    .collect();
                frustum.lines.push(line(LINE_LIST, 0.004, points, FRUSTUM));
                entities.push(frustum);
            }
        }
        Self {
            deletions: vec![SceneEntityDeletion {
                timestamp: time,
                kind: DELETE_ALL,
                id: String::new(),
            }],
            entities,
        }
    }
}

// ---------------------------------------------------------------- camera

/// `foxglove.CameraCalibration` (pinhole, no distortion).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraCalibration {
    pub timestamp: Time,
    pub frame_id: String,
    pub width: u32,
    pub height: u32,
    pub distortion_model: String,
    #[serde(rename = "D")]
    pub d: Vec<f64>,
    #[serde(rename = "K")]
    pub k: [f64; 9],
    #[serde(rename = "R")]
    pub r: [f64; 9],
    #[serde(rename = "P")]
    pub p: [f64; 12],
}

impl CameraCalibration {
    pub fn new(c: &CameraIntrinsics, wall_ns: u64) -> Self {
        Self {
            timestamp: Time::from_ns(wall_ns),
            frame_id: CAMERA.into(),
            width: c.width_px.max(0.0) as u32,
            height: c.height_px.max(0.0) as u32,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [c.px, 0.0, c.u0, 0.0, c.py, c.v0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                c.px, 0.0, c.u0, 0.0, 0.0, c.py, c.v0, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
        }
    }
}

/// `foxglove.Point2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Point2 {
    pub x: f64,
    pub y: f64,
}

/// `foxglove.PointsAnnotation` (`type`: 1 points, 4 line list).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointsAnnotation {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub kind: u32,
    pub points: Vec<Point2>,
    pub outline_color: Color,
    pub outline_colors: Vec<Color>,
    pub fill_color: Color,
    pub thickness: f64,
}

pub const POINTS: u32 = 1;
pub const ANNOTATION_LINE_LIST: u32 = 4;

/// `foxglove.ImageAnnotations`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImageAnnotations {
    pub circles: Vec<Value>,
    pub points: Vec<PointsAnnotation>,
    pub texts: Vec<Value>,
}

fn annotation(
    time: Time,
    kind: u32,
    points: Vec<Point2>,
    color: Color,
    thickness: f64,
) -> PointsAnnotation {
    PointsAnnotation {
        timestamp: time,
        kind,
        points,
        outline_color: color,
        outline_colors: Vec::new(),
        fill_color: color,
        thickness,
    }
}

impl ImageAnnotations {
    /// Current points (green), desired points (red) and the error segment
    /// from each current point to its desired one (yellow).
    pub fn new(t: &Telemetry, wall_ns: u64) -> Self {
        let time = Time::from_ns(wall_ns);
        let n = (t.n_points as usize).min(t.points_px.len());
        let px = |p: &[f64; 2]| Point2 { x: p[0], y: p[1] };
        let current: Vec<Point2> = t.points_px[..n].iter().map(px).collect();
        let desired: Vec<Point2> = t.desired_px[..n].iter().map(px).collect();
        let error = current
            .iter()
            .zip(&desired)
            .flat_map(|(a, b)| [*a, *b])
            .collect();
        Self {
            circles: Vec::new(),
            points: vec![
                annotation(time, POINTS, current, CURRENT, 6.0),
                annotation(time, POINTS, desired, DESIRED, 6.0),
                annotation(time, ANNOTATION_LINE_LIST, error, ERROR, 1.0),
            ],
            texts: Vec::new(),
        }
    }
}

// ---------------------------------------------------------------- schemas

fn time_schema(d: &str) -> Value {
    object(
        d,
        &[
            ("sec", unsigned("seconds")),
            ("nsec", unsigned("nanoseconds")),
        ],
        &[],
    )
}

fn xyz(d: &str) -> Value {
    object(
        d,
        &[("x", number("x")), ("y", number("y")), ("z", number("z"))],
        &[],
    )
}

fn quaternion(d: &str) -> Value {
    object(
        d,
        &[
            ("x", number("x")),
            ("y", number("y")),
            ("z", number("z")),
            ("w", number("w")),
        ],
        &[],
    )
}

fn pose_schema(d: &str) -> Value {
    object(
        d,
        &[
            ("position", xyz("position, m")),
            ("orientation", quaternion("orientation")),
        ],
        &[],
    )
}

fn color(d: &str) -> Value {
    object(
        d,
        &[
            ("r", number("red 0..1")),
            ("g", number("green 0..1")),
            ("b", number("blue 0..1")),
            ("a", number("alpha 0..1")),
        ],
        &[],
    )
}

/// An array of objects the servod messages leave empty (schema: no fields).
fn unused(d: &str) -> Value {
    array(object(d, &[], &[]), d)
}

/// Every `foxglove.*` topic with its schema.
pub fn specs() -> Vec<crate::topics::TopicSpec> {
    use crate::topics::TopicSpec;
    let transform = object(
        "transform from parent to child",
        &[
            ("timestamp", time_schema("time of the transform")),
            ("parent_frame_id", string("parent frame")),
            ("child_frame_id", string("child frame")),
            ("translation", xyz("translation, m")),
            ("rotation", quaternion("rotation")),
        ],
        &[],
    );
    let sphere = object(
        "sphere",
        &[
            ("pose", pose_schema("centre")),
            ("size", xyz("diameters, m")),
            ("color", color("colour")),
        ],
        &[],
    );
    let cylinder = object(
        "cylinder, axis along z of its pose",
        &[
            ("pose", pose_schema("centre and axis")),
            ("size", xyz("diameters along x and y, height along z, m")),
            ("bottom_scale", number("bottom diameter / size")),
            ("top_scale", number("top diameter / size")),
            ("color", color("colour")),
        ],
        &[],
    );
    let line = object(
        "line",
        &[
            (
                "type",
                enumeration(
                    "line kind",
                    &[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)],
                ),
            ),
            ("pose", pose_schema("origin of the points")),
            ("thickness", number("thickness, m")),
            ("scale_invariant", boolean("thickness in px instead of m")),
            ("points", array(xyz("point"), "points, m")),
            ("color", color("colour")),
            ("colors", array(color("colour"), "per-point colours")),
            (
                "indices",
                array(
                    serde_json::json!({"type": "integer", "minimum": 0}),
                    "indices into points",
                ),
            ),
        ],
        &[],
    );
    let entity = object(
        "scene entity",
        &[
            ("timestamp", time_schema("time")),
            ("frame_id", string("frame of the entity")),
            ("id", string("entity id")),
            (
                "lifetime",
                object(
                    "lifetime (0 = until replaced)",
                    &[("sec", schema::integer("s")), ("nsec", unsigned("ns"))],
                    &[],
                ),
            ),
            ("frame_locked", boolean("moves with its frame")),
            (
                "metadata",
                array(
                    object(
                        "key/value",
                        &[("key", string("key")), ("value", string("value"))],
                        &[],
                    ),
                    "metadata",
                ),
            ),
            ("arrows", unused("arrows (unused)")),
            ("cubes", unused("cubes (unused)")),
            ("spheres", array(sphere, "spheres")),
            ("cylinders", array(cylinder, "cylinders")),
            ("lines", array(line, "lines")),
            ("triangles", unused("triangles (unused)")),
            ("texts", unused("texts (unused)")),
            ("models", unused("models (unused)")),
        ],
        &[],
    );
    let deletion = object(
        "deletion",
        &[
            ("timestamp", time_schema("time")),
            (
                "type",
                enumeration("what to delete", &[("MATCHING_ID", 0), ("ALL", 1)]),
            ),
            ("id", string("entity id")),
        ],
        &[],
    );
    let point2 = object(
        "point, px",
        &[("x", number("x, px")), ("y", number("y, px"))],
        &[],
    );
    let points_annotation = object(
        "points annotation",
        &[
            ("timestamp", time_schema("time")),
            (
                "type",
                enumeration(
                    "kind",
                    &[
                        ("UNKNOWN", 0),
                        ("POINTS", 1),
                        ("LINE_LOOP", 2),
                        ("LINE_STRIP", 3),
                        ("LINE_LIST", 4),
                    ],
                ),
            ),
            ("points", array(point2, "points, px")),
            ("outline_color", color("outline colour")),
            (
                "outline_colors",
                array(color("colour"), "per-point outline colours"),
            ),
            ("fill_color", color("fill colour")),
            ("thickness", number("stroke thickness, px")),
        ],
        &[],
    );
    vec![
        TopicSpec {
            topic: topic::TF,
            schema_name: "foxglove.FrameTransforms",
            schema: root(
                "foxglove.FrameTransforms",
                "The arm's link frames, the camera and the target",
                &[("transforms", array(transform, "transforms"))],
                &[],
            ),
        },
        TopicSpec {
            topic: topic::SCENE,
            schema_name: "foxglove.SceneUpdate",
            schema: root(
                "foxglove.SceneUpdate",
                "The arm's links, the target points, the occluder, the camera frustum",
                &[
                    ("deletions", array(deletion, "deletions")),
                    ("entities", array(entity, "entities")),
                ],
                &[],
            ),
        },
        TopicSpec {
            topic: topic::CALIBRATION,
            schema_name: "foxglove.CameraCalibration",
            schema: root(
                "foxglove.CameraCalibration",
                "Pinhole model of the eye-in-hand camera",
                &[
                    ("timestamp", time_schema("time")),
                    ("frame_id", string("camera frame")),
                    ("width", unsigned("image width, px")),
                    ("height", unsigned("image height, px")),
                    ("distortion_model", string("distortion model")),
                    ("D", numbers("distortion coefficients")),
                    ("K", numbers("intrinsic matrix, row-major 3x3")),
                    ("R", numbers("rectification matrix, row-major 3x3")),
                    ("P", numbers("projection matrix, row-major 3x4")),
                ],
                &[],
            ),
        },
        TopicSpec {
            topic: topic::ANNOTATIONS,
            schema_name: "foxglove.ImageAnnotations",
            schema: root(
                "foxglove.ImageAnnotations",
                "Current and desired image points",
                &[
                    ("circles", unused("circles (unused)")),
                    ("points", array(points_annotation, "points annotations")),
                    ("texts", unused("texts (unused)")),
                ],
                &[],
            ),
        },
    ]
}

/// The 3D and Image panel messages of one moment, as (topic, JSON):
/// transforms (with a robot), scene, calibration (with a sensor sample)
/// and annotations. Without a robot (`RobotModels::for_sample` refused the
/// joint sample) no frames are sent and the scene holds no arm.
pub fn scene_messages(
    robot: Option<&dyn Robot>,
    e_m_c: &Isometry3<f64>,
    t: &Telemetry,
    sensor: Option<&SensorSample>,
    wall_ns: u64,
) -> Vec<(&'static str, Vec<u8>)> {
    let j = |v: Result<Vec<u8>, serde_json::Error>| v.unwrap_or_default();
    let mut out = Vec::with_capacity(4);
    if let Some(robot) = robot {
        let tf = FrameTransforms::new(robot, &t.q, e_m_c, sensor, wall_ns);
        out.push((topic::TF, j(serde_json::to_vec(&tf))));
    }
    let scene = SceneUpdate::new(robot, &t.q, sensor, wall_ns);
    out.push((topic::SCENE, j(serde_json::to_vec(&scene))));
    if let Some(s) = sensor {
        out.push((
            topic::CALIBRATION,
            j(serde_json::to_vec(&CameraCalibration::new(
                &s.camera, wall_ns,
            ))),
        ));
    }
    out.push((
        topic::ANNOTATIONS,
        j(serde_json::to_vec(&ImageAnnotations::new(t, wall_ns))),
    ));
    out
}

/// A point of the target in the base frame: fMe · eMc · cMo · oP.
pub fn target_point_in_world(
    robot: &dyn Robot,
    q: &[f64; MAX_DOF],
    e_m_c: &Isometry3<f64>,
    s: &SensorSample,
    i: usize,
) -> Point3<f64> {
    robot.f_m_e(q) * e_m_c * c_m_o(s) * Point3::from(s.o_p_points_m[i])
}
