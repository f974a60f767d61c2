//! The viewer-readable topics: one quantity worth plotting per topic, and
//! the decoded inputs of the loop. The same topics, with the same schemas,
//! are advertised live by `servod-bridge --foxglove` and written by
//! `servod --record`, so one Foxglove layout works on both.
//!
//! | topic | schema | fields |
//! |---|---|---|
//! | `/servod/telemetry` | `servod.Telemetry` | the whole `servoctl watch --json` record |
//! | `/servod/error` | `servod.TaskError` | `error_norm`, `error_px` |
//! | `/servod/image_points` | `servod.ImagePoints` | `current[i].u/.v`, `desired[i].u/.v` (px) |
//! | `/servod/joints` | `servod.JointRange` | `q_rad`, `limit_distance`, `fraction[i]` (0 lower limit … 1 upper) |
//! | `/servod/weights` | `servod.ConstraintWeights` | `weights[i]` (h_i), `active_constraints`, `alpha` |
//! | `/servod/lambda` | `servod.Gain` | `lambda_per_s`, `scheme`, `blend` |
//! | `/servod/latency` | `servod.LoopLatency` | compute / tick / wake jitter (µs), misses |
//! | `/servod/joint_state` | `servod.JointState` | the plant's joint sample, decoded |
//! | `/servod/sensor` | `servod.SensorSample` | the camera's image points, target pose, occluder, decoded |
//! | `/servod/command` | `servod.JointVelocityCommand` | the command sent to the plant, decoded |
//!
//! The 3D and Image panel topics (`foxglove.*`) are in [`crate::scene`]. Every
//! servod message carries `tick` / `stamp_ns` or `seq` / `stamp_ns` (loop or
//! plant time, CLOCK_MONOTONIC ns) so it can be matched with
//! `servoctl watch --json`; the MCAP log time and the live log time are wall
//! clock. A value that is not a number is an absent field.

use crate::names::{plant_state_name, robot_name};
use crate::schema::{self, finite, stamped};
use crate::telemetry::{pixels, Pixel, TelemetryRecord};
use serde::Serialize;
use serde_json::Value;
use shm_types::{
    ImagePoint, JointState, JointVelocityCommand, SensorSample, Telemetry, MAX_JOINTS,
};

/// One viewer-readable channel: topic, schema name, JSON Schema.
#[derive(Debug, Clone)]
pub struct TopicSpec {
    pub topic: &'static str,
    pub schema_name: &'static str,
    pub schema: Value,
}

pub mod topic {
    pub const TELEMETRY: &str = "/servod/telemetry";
    pub const ERROR: &str = "/servod/error";
    pub const IMAGE_POINTS: &str = "/servod/image_points";
    pub const JOINTS: &str = "/servod/joints";
    pub const WEIGHTS: &str = "/servod/weights";
    pub const LAMBDA: &str = "/servod/lambda";
    pub const LATENCY: &str = "/servod/latency";
    pub const JOINT_STATE: &str = "/servod/joint_state";
    pub const SENSOR: &str = "/servod/sensor";
    pub const COMMAND: &str = "/servod/command";
}

/// `/servod/error`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskError {
    pub tick: u64,
    pub stamp_ns: u64,
    /// ‖e‖ of the main task (normalized image units for IBVS).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_norm: Option<f64>,
    /// RMS feature error, px (absent when the task is not in the image).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_px: Option<f64>,
}

/// `/servod/image_points`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImagePoints {
    pub tick: u64,
    pub stamp_ns: u64,
    pub current: Vec<Pixel>,
    pub desired: Vec<Pixel>,
}

/// `/servod/joints`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointRange {
    pub tick: u64,
    pub stamp_ns: u64,
    pub q_rad: Vec<f64>,
    /// Distance to the nearest limit as a fraction of the range (0.5 = middle).
    pub limit_distance: Vec<f64>,
    /// (q − q_min) / (q_max − q_min): 0 at the lower limit, 1 at the upper
    /// (absent until the plant's limits are known).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fraction: Option<Vec<f64>>,
}

/// `/servod/weights`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintWeights {
    pub tick: u64,
    pub stamp_ns: u64,
    /// h_i of the fusion / weighted schemes (joints, then image u,v, then markers).
    pub weights: Vec<f64>,
    pub active_constraints: u32,
    /// Local-minimum escape factor α (1 when unused).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
}

/// `/servod/lambda`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gain {
    pub tick: u64,
    pub stamp_ns: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda_per_s: Option<f64>,
    pub scheme: String,
    /// Blend factor of a switch in progress (1 = done).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub blend: Option<f64>,
}

/// `/servod/latency`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopLatency {
    pub tick: u64,
    pub stamp_ns: u64,
    pub compute_us: f64,
    pub tick_us: f64,
    pub wake_jitter_us: f64,
    pub worst_compute_us: f64,
    pub missed_deadlines: u64,
}

/// Joint limits of the plant, from its joint stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub n_joints: usize,
    pub q_min: [f64; MAX_JOINTS],
    pub q_max: [f64; MAX_JOINTS],
}

impl JointLimits {
    pub fn from_joint_state(j: &JointState) -> Self {
        Self {
            n_joints: (j.n_joints as usize).min(MAX_JOINTS),
            q_min: j.q_min,
            q_max: j.q_max,
        }
    }

    /// Position of joint `i` in its range: 0 at the lower limit, 1 at the
    /// upper; `None` for a joint without a valid range.
    pub fn fraction(&self, i: usize, q: f64) -> Option<f64> {
        let (lo, hi) = (*self.q_min.get(i)?, *self.q_max.get(i)?);
        (i < self.n_joints && hi > lo && q.is_finite()).then(|| (q - lo) / (hi - lo))
    }
}

fn us(ns: u64) -> f64 {
    ns as f64 * 1e-3
}

impl TaskError {
    pub fn new(t: &Telemetry) -> Self {
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            error_norm: finite(t.error_norm),
            error_px: finite(t.error_px),
        }
    }
}

impl ImagePoints {
    pub fn new(t: &Telemetry) -> Self {
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            current: pixels(&t.points_px, t.n_points),
            desired: pixels(&t.desired_px, t.n_points),
        }
    }
}

impl JointRange {
    pub fn new(t: &Telemetry, limits: Option<&JointLimits>) -> Self {
        let n = limits.map_or(MAX_JOINTS, |l| l.n_joints);
        let fraction = limits.and_then(|l| (0..n).map(|i| l.fraction(i, t.q[i])).collect());
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            q_rad: t.q[..n].to_vec(),
            limit_distance: t.joint_limit_distance[..n].to_vec(),
            fraction,
        }
    }
}

impl ConstraintWeights {
    pub fn new(t: &Telemetry) -> Self {
        let n = (t.n_weights as usize).min(t.weights.len());
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            weights: t.weights[..n].to_vec(),
            active_constraints: t.active_constraints,
            alpha: finite(t.alpha),
        }
    }
}

impl Gain {
    pub fn new(t: &Telemetry) -> Self {
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            lambda_per_s: finite(t.lambda),
            scheme: t.scheme.to_string(),
            blend: finite(t.blend),
        }
    }
}

impl LoopLatency {
    pub fn new(t: &Telemetry) -> Self {
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            compute_us: us(t.compute_ns),
            tick_us: us(t.tick_ns),
            wake_jitter_us: t.wake_jitter_ns as f64 * 1e-3,
            worst_compute_us: us(t.worst_compute_ns),
            missed_deadlines: t.missed_deadlines,
        }
    }
}

// ---------------------------------------------------------------- decoded inputs

/// `/servod/joint_state`: the plant's `shm_types::JointState`, decoded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointStateJson {
    pub seq: u64,
    pub stamp_ns: u64,
    pub sim_time_ns: u64,
    pub robot: &'static str,
    pub plant_state: &'static str,
    pub plant_flags: u32,
    pub q_rad: Vec<f64>,
    pub dq_rad_per_s: Vec<f64>,
    pub q_min_rad: Vec<f64>,
    pub q_max_rad: Vec<f64>,
    pub limit_flags: Vec<u8>,
    pub applied_command_seq: u64,
}

impl JointStateJson {
    pub fn new(j: &JointState) -> Self {
        let n = (j.n_joints as usize).min(MAX_JOINTS);
        Self {
            seq: j.seq,
            stamp_ns: j.stamp_ns,
            sim_time_ns: j.sim_time_ns,
            robot: robot_name(j.robot),
            plant_state: plant_state_name(j.plant_state),
            plant_flags: j.plant_flags,
            q_rad: j.q[..n].to_vec(),
            dq_rad_per_s: j.dq[..n].to_vec(),
            q_min_rad: j.q_min[..n].to_vec(),
            q_max_rad: j.q_max[..n].to_vec(),
            limit_flags: j.limit_flags[..n].to_vec(),
            applied_command_seq: j.applied_command_seq,
        }
    }
}

/// One image point of a sensor sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensedPoint {
    pub u_px: f64,
    pub v_px: f64,
    /// Normalized image coordinates and depth (m) in the camera frame.
    pub x: f64,
    pub y: f64,
    pub z_m: f64,
    pub visible: bool,
}

impl SensedPoint {
    fn new(p: &ImagePoint) -> Self {
        Self {
            u_px: p.u_px,
            v_px: p.v_px,
            x: p.x,
            y: p.y,
            z_m: p.z_m,
            visible: p.visible == 1,
        }
    }

    fn schema() -> Value {
        schema::object(
            "an image point",
            &[
                ("u_px", schema::number("column, px")),
                ("v_px", schema::number("row, px")),
                ("x", schema::number("normalized x = X/Z")),
                ("y", schema::number("normalized y = Y/Z")),
                ("z_m", schema::number("depth Z in the camera frame, m")),
                ("visible", schema::boolean("in the image and not occluded")),
            ],
            &[],
        )
    }
}

/// The occluder of a sensor sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OccluderJson {
    pub visible: bool,
    pub centre: SensedPoint,
    pub radius_m: f64,
}

/// `/servod/sensor`: the camera's `shm_types::SensorSample`, decoded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorJson {
    pub seq: u64,
    pub stamp_ns: u64,
    pub joint_seq: u64,
    pub points: Vec<SensedPoint>,
    pub visible_points: u32,
    /// Pose of the target in the camera frame cMo: translation (m), θu (rad).
    pub c_t_o_m: [f64; 3],
    pub c_thetau_o_rad: [f64; 3],
    #[serde(skip_serializing_if = "Option::is_none")]
    pub occluder: Option<OccluderJson>,
    pub markers: Vec<SensedPoint>,
}

impl SensorJson {
    pub fn new(s: &SensorSample) -> Self {
        let o = &s.occluder;
        Self {
            seq: s.seq,
            stamp_ns: s.stamp_ns,
            joint_seq: s.joint_seq,
            points: s.points().iter().map(SensedPoint::new).collect(),
            visible_points: s.visible_points() as u32,
            c_t_o_m: s.c_t_o_m,
            c_thetau_o_rad: s.c_thetau_o_rad,
            occluder: (o.present == 1).then(|| OccluderJson {
                visible: o.visible == 1,
                centre: SensedPoint::new(&o.centre),
                radius_m: o.radius_m,
            }),
            markers: s.markers().iter().map(SensedPoint::new).collect(),
        }
    }
}

/// `/servod/command`: the `shm_types::JointVelocityCommand` sent to the plant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommandJson {
    pub seq: u64,
    pub stamp_ns: u64,
    pub tick: u64,
    pub fault_bits: u32,
    pub dq_rad_per_s: Vec<f64>,
    pub joint_seq: u64,
    pub sensor_seq: u64,
}

impl CommandJson {
    pub fn new(c: &JointVelocityCommand, n_joints: usize) -> Self {
        Self {
            seq: c.seq,
            stamp_ns: c.stamp_ns,
            tick: c.tick,
            fault_bits: c.fault,
            dq_rad_per_s: c.dq[..n_joints.min(MAX_JOINTS)].to_vec(),
            joint_seq: c.joint_seq,
            sensor_seq: c.sensor_seq,
        }
    }
}

// ---------------------------------------------------------------- schemas

/// Every topic of this module with its schema, in the order of the table.
pub fn specs() -> Vec<TopicSpec> {
    use schema::{array, number, numbers, object, root, string, unsigned};
    let spec = |topic, name, schema| TopicSpec {
        topic,
        schema_name: name,
        schema,
    };
    let pixel_array = |d| array(Pixel::schema("image point"), d);
    vec![
        spec(
            topic::TELEMETRY,
            "servod.Telemetry",
            TelemetryRecord::schema(),
        ),
        spec(
            topic::ERROR,
            "servod.TaskError",
            root(
                "servod.TaskError",
                "Error of the main task",
                &stamped(vec![
                    (
                        "error_norm",
                        number("task error norm (absent without a task)"),
                    ),
                    (
                        "error_px",
                        number("RMS image error, px (absent without an image task)"),
                    ),
                ]),
                &["error_norm", "error_px"],
            ),
        ),
        spec(
            topic::IMAGE_POINTS,
            "servod.ImagePoints",
            root(
                "servod.ImagePoints",
                "Current and desired image points, px",
                &stamped(vec![
                    ("current", pixel_array("current image points")),
                    ("desired", pixel_array("desired image points")),
                ]),
                &[],
            ),
        ),
        spec(
            topic::JOINTS,
            "servod.JointRange",
            root(
                "servod.JointRange",
                "Joint positions and their place in the joint range",
                &stamped(vec![
                    ("q_rad", numbers("joint positions, rad (m prismatic)")),
                    (
                        "limit_distance",
                        numbers("distance to the nearest limit, fraction of the range"),
                    ),
                    (
                        "fraction",
                        numbers("(q - q_min) / (q_max - q_min), absent until the limits are known"),
                    ),
                ]),
                &["fraction"],
            ),
        ),
        spec(
            topic::WEIGHTS,
            "servod.ConstraintWeights",
            root(
                "servod.ConstraintWeights",
                "Constraint weights h_i, active constraints, escape factor alpha",
                &stamped(vec![
                    (
                        "weights",
                        numbers("h_i: joints, then image u, v, then markers"),
                    ),
                    ("active_constraints", unsigned("active constraints")),
                    (
                        "alpha",
                        number("local-minimum escape factor (1 when unused)"),
                    ),
                ]),
                &["alpha"],
            ),
        ),
        spec(
            topic::LAMBDA,
            "servod.Gain",
            root(
                "servod.Gain",
                "Gain lambda (1/s) of the active scheme",
                &stamped(vec![
                    ("lambda_per_s", number("gain, 1/s")),
                    ("scheme", string("active scheme")),
                    (
                        "blend",
                        number("blend factor of a switch in progress (1 = done)"),
                    ),
                ]),
                &["lambda_per_s", "blend"],
            ),
        ),
        spec(
            topic::LATENCY,
            "servod.LoopLatency",
            root(
                "servod.LoopLatency",
                "Loop timing, µs",
                &stamped(vec![
                    ("compute_us", number("control law time, µs")),
                    ("tick_us", number("whole tick time, µs")),
                    ("wake_jitter_us", number("wake time minus deadline, µs")),
                    (
                        "worst_compute_us",
                        number("worst control law time so far, µs"),
                    ),
                    ("missed_deadlines", unsigned("missed deadlines so far")),
                ]),
                &[],
            ),
        ),
        spec(
            topic::JOINT_STATE,
            "servod.JointState",
            root(
                "servod.JointState",
                "The plant's joint sample (shm_types::JointState), decoded",
                &[
                    ("seq", unsigned("sample sequence number")),
                    (
                        "stamp_ns",
                        unsigned("plant time of the sample, CLOCK_MONOTONIC ns"),
                    ),
                    ("sim_time_ns", unsigned("simulated time, ns")),
                    ("robot", string("robot model")),
                    (
                        "plant_state",
                        string("stopped, velocity-control or emergency-stop"),
                    ),
                    ("plant_flags", unsigned("plant flag bits")),
                    ("q_rad", numbers("joint positions, rad (m prismatic)")),
                    (
                        "dq_rad_per_s",
                        numbers("joint velocities, rad/s (m/s prismatic)"),
                    ),
                    ("q_min_rad", numbers("lower joint limits")),
                    ("q_max_rad", numbers("upper joint limits")),
                    (
                        "limit_flags",
                        array(
                            serde_json::json!({"type": "integer", "minimum": 0}),
                            "per-joint limit flag bits",
                        ),
                    ),
                    (
                        "applied_command_seq",
                        unsigned("seq of the command last applied"),
                    ),
                ],
                &[],
            ),
        ),
        spec(
            topic::SENSOR,
            "servod.SensorSample",
            root(
                "servod.SensorSample",
                "The camera's sample (shm_types::SensorSample), decoded",
                &[
                    ("seq", unsigned("sample sequence number")),
                    (
                        "stamp_ns",
                        unsigned("plant time of the sample, CLOCK_MONOTONIC ns"),
                    ),
                    (
                        "joint_seq",
                        unsigned("seq of the joint sample it was taken at"),
                    ),
                    ("points", array(SensedPoint::schema(), "target points")),
                    ("visible_points", unsigned("visible target points")),
                    ("c_t_o_m", numbers("target position in the camera frame, m")),
                    (
                        "c_thetau_o_rad",
                        numbers("target orientation in the camera frame, θu rad"),
                    ),
                    (
                        "occluder",
                        object(
                            "the occluding disc (absent when there is none)",
                            &[
                                ("visible", schema::boolean("in front of the camera")),
                                ("centre", SensedPoint::schema()),
                                ("radius_m", number("radius, m")),
                            ],
                            &[],
                        ),
                    ),
                    (
                        "markers",
                        array(SensedPoint::schema(), "eye-to-hand markers"),
                    ),
                ],
                &["occluder"],
            ),
        ),
        spec(
            topic::COMMAND,
            "servod.JointVelocityCommand",
            root(
                "servod.JointVelocityCommand",
                "The command sent to the plant (shm_types::JointVelocityCommand), decoded",
                &[
                    ("seq", unsigned("command sequence number")),
                    (
                        "stamp_ns",
                        unsigned("loop time of the command, CLOCK_MONOTONIC ns"),
                    ),
                    ("tick", unsigned("loop tick")),
                    ("fault_bits", unsigned("fault bits (0 = healthy)")),
                    (
                        "dq_rad_per_s",
                        numbers("commanded joint velocities, rad/s (m/s prismatic)"),
                    ),
                    ("joint_seq", unsigned("joint sample used")),
                    ("sensor_seq", unsigned("sensor sample used")),
                ],
                &[],
            ),
        ),
    ]
}

/// The messages derived from one telemetry sample, as (topic, JSON), in the
/// order of [`specs`] (telemetry first).
pub fn telemetry_messages(
    t: &Telemetry,
    limits: Option<&JointLimits>,
) -> [(&'static str, Vec<u8>); 7] {
    // Plain numbers, strings and vectors: serialization cannot fail.
    let j = |v: Result<Vec<u8>, serde_json::Error>| v.unwrap_or_default();
    [
        (
            topic::TELEMETRY,
            j(serde_json::to_vec(&TelemetryRecord::from(t))),
        ),
        (topic::ERROR, j(serde_json::to_vec(&TaskError::new(t)))),
        (
            topic::IMAGE_POINTS,
            j(serde_json::to_vec(&ImagePoints::new(t))),
        ),
        (
            topic::JOINTS,
            j(serde_json::to_vec(&JointRange::new(t, limits))),
        ),
        (
            topic::WEIGHTS,
            j(serde_json::to_vec(&ConstraintWeights::new(t))),
        ),
        (topic::LAMBDA, j(serde_json::to_vec(&Gain::new(t)))),
        (topic::LATENCY, j(serde_json::to_vec(&LoopLatency::new(t)))),
    ]
}
