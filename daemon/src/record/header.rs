//! The recording's header: everything needed to rebuild the controller
//! (`ControllerConfig`, `TaskConfig` with eMc, the start-up parameters, the
//! configured robot), plus the scheme, git revision and formats, stored as
//! the MCAP metadata record `servod` (string keys; structured values as
//! JSON). Floats are written by serde_json with `float_roundtrip`, so they
//! parse back bit for bit.
//!
//! `servod-record/3` added the key `robot` (absent: no configured robot,
//! servod followed the model each sample names); `servod-record/2` files,
//! which have no such key, still replay.

use crate::controller::ControllerConfig;
use crate::limited::Limited;
use crate::param_value::ParamValue;
use kinematics::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use kinematics::{Robot, RobotSpec, UrdfRobot, MAX_DOF};
use serde::{Deserialize, Serialize};
use servo::prediction::FeaturePrediction;
use servo::shaping::ShapingLimits;
use servo::task::{TaskConfig, TaskKind};
use sha2::{Digest, Sha256};
use shm_types::RobotCode;
use std::collections::BTreeMap;

/// Name of the header metadata record.
pub const METADATA_NAME: &str = "servod";
/// Version of the recording layout (channels, tick stamps, header keys).
pub const RECORD_FORMAT: &str = "servod-record/3";
/// Older layouts this servod still replays (the same channels and tick
/// stamps; their headers lack the keys added since).
pub const READABLE_RECORD_FORMATS: &[&str] = &["servod-record/2"];
/// The git revision servod was built from (build.rs), or "unknown".
pub const GIT_REVISION: &str = env!("SERVOD_GIT_REVISION");

/// Header metadata keys.
pub mod key {
    pub const RECORD_FORMAT: &str = "record_format";
    pub const PAYLOAD_FORMAT: &str = "payload_format_version";
    pub const SCHEME: &str = "scheme";
    pub const PARAMETERS: &str = "parameters";
    pub const GIT_REVISION: &str = "git_revision";
    pub const SERVOD_VERSION: &str = "servod_version";
    pub const MODE: &str = "mode";
    pub const CONTROLLER: &str = "controller";
    pub const TASK: &str = "task";
    /// The configured robot (`RobotRecord` as JSON); absent: none.
    pub const ROBOT: &str = "robot";
}

/// A start-up parameter `schemes.<scheme>.<name>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Param {
    pub scheme: String,
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub choice: Option<String>,
}

impl Param {
    pub fn from_config(scheme: &str, name: &str, v: &ParamValue) -> Self {
        let (value, choice) = match v {
            ParamValue::Number(x) => (Some(*x), None),
            ParamValue::Choice(c) => (None, Some(c.clone())),
        };
        Self {
            scheme: scheme.into(),
            name: name.into(),
            value,
            choice,
        }
    }

    pub fn to_config(&self) -> Option<ParamValue> {
        match (&self.value, &self.choice) {
            (Some(x), None) => Some(ParamValue::Number(*x)),
            (None, Some(c)) => Some(ParamValue::Choice(c.clone())),
            _ => None,
        }
    }
}

/// `ControllerConfig` as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerSettings {
    pub period_ns: u64,
    pub max_sample_age_ns: u64,
    /// Absent in recordings made before issue 23: the default.
    #[serde(default = "default_stale_frames")]
    pub stale_frames: u32,
    /// "none" or "joint"; absent before issue 23: "joint".
    #[serde(default = "default_prediction")]
    pub feature_prediction: String,
    /// Acceleration / jerk limits on q̇; absent (before issue 23, or off): none.
    #[serde(default)]
    pub shaping: Option<ShapingRecord>,
    pub blend_s: f64,
    pub lockstep: bool,
    pub initial_scheme: String,
}

/// `servo::shaping::ShapingLimits` as recorded, per joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShapingRecord {
    pub acceleration_rad_s2: [f64; MAX_DOF],
    pub jerk_rad_s3: [f64; MAX_DOF],
}

impl From<ShapingLimits> for ShapingRecord {
    fn from(l: ShapingLimits) -> Self {
        Self {
            acceleration_rad_s2: l.acceleration,
            jerk_rad_s3: l.jerk,
        }
    }
}

impl From<ShapingRecord> for ShapingLimits {
    fn from(r: ShapingRecord) -> Self {
        Self {
            acceleration: r.acceleration_rad_s2,
            jerk: r.jerk_rad_s3,
        }
    }
}

fn default_stale_frames() -> u32 {
    crate::controller::DEFAULT_STALE_FRAMES
}

fn default_prediction() -> String {
    FeaturePrediction::Joint.name().into()
}

/// A rigid transform: translation (m) and unit quaternion (i, j, k, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub t_m: [f64; 3],
    pub q_ijkw: [f64; 4],
}

/// `TaskConfig` as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskSettings {
    pub kind: String,
    pub e_m_c: Pose,
    pub cd_m_o: Pose,
    pub min_visible_points: usize,
    pub visibility_constraints: bool,
    pub eye_to_hand_constraints: bool,
}

/// The configured robot as stored: enough to rebuild the very model servod
/// servoed, without the file it was read from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotRecord {
    /// The spec as configured (`viper850`, `urdf:/path/arm.urdf`).
    pub spec: String,
    /// The wire code the plant's samples carry (`shm_types::RobotCode`).
    pub code: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_link: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_link: Option<String>,
    /// The URDF document of a `urdf:` robot, as read at start-up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<String>,
    /// SHA-256 of `urdf` (hex): which file it was, and a check on the text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf_sha256: Option<String>,
    pub dof: usize,
    /// The model's limits as servoed (rad or m, rad/s or m/s; `dof` each).
    pub q_min: Vec<f64>,
    pub q_max: Vec<f64>,
    pub dq_max: Vec<f64>,
}

/// SHA-256 of a text, lower-case hex.
pub fn sha256_hex(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl RobotRecord {
    /// The record of a loaded model (`urdf`: the document of a URDF robot).
    pub fn of(
        spec: &RobotSpec,
        code: RobotCode,
        links: (Option<&str>, Option<&str>),
        urdf: Option<String>,
        robot: &dyn Robot,
    ) -> Self {
        let n = robot.dof();
        Self {
            spec: spec.to_string(),
            code: code.code(),
            base_link: links.0.map(str::to_owned),
            tip_link: links.1.map(str::to_owned),
            urdf_sha256: urdf.as_deref().map(sha256_hex),
            urdf,
            dof: n,
            q_min: robot.q_min()[..n].to_vec(),
            q_max: robot.q_max()[..n].to_vec(),
            dq_max: robot.dq_max()[..n].to_vec(),
        }
    }

    /// The model again: the stored URDF document (checked against its
    /// hash) or the built-in model, with the stored limits.
    pub fn rebuild(&self) -> Result<(RobotCode, Box<dyn Robot>), HeaderError> {
        let bad = |message: String| HeaderError::Invalid {
            key: key::ROBOT,
            message,
        };
        let code = RobotCode::try_from(self.code).map_err(|e| bad(e.to_string()))?;
        let spec: RobotSpec = self.spec.parse().map_err(|e| bad(format!("{e}")))?;
        let model: Box<dyn Robot> = match &spec {
            RobotSpec::Urdf(_) => {
                let text = self
                    .urdf
                    .as_deref()
                    .ok_or_else(|| bad(format!("{} without its URDF document", self.spec)))?;
                let sum = sha256_hex(text);
                if self.urdf_sha256.as_deref() != Some(sum.as_str()) {
                    return Err(bad(format!(
                        "the stored URDF has SHA-256 {sum}, the header says {:?}",
                        self.urdf_sha256
                    )));
                }
                let link = |l: &Option<String>, role: &str| {
                    l.clone().ok_or_else(|| bad(format!("no {role} link")))
                };
                let (base, tip) = (link(&self.base_link, "base")?, link(&self.tip_link, "tip")?);
                let robot = UrdfRobot::from_str(text, &base, &tip)
                    .map_err(|e| bad(format!("{}: {e}", self.spec)))?;
                Box::new(robot)
            }
            RobotSpec::Builtin(_) => spec.load(None, None).map_err(|e| bad(format!("{e}")))?,
        };
        let n = model.dof();
        let limits = |v: &[f64], what: &str| -> Result<[f64; MAX_DOF], HeaderError> {
            if v.len() != n || self.dof != n {
                return Err(bad(format!(
                    "{what} has {} values, the model {n} joints",
                    v.len()
                )));
            }
            let mut out = [0.0; MAX_DOF];
            out[..n].copy_from_slice(v);
            Ok(out)
        };
        let (lo, hi, dq) = (
            limits(&self.q_min, "q_min")?,
            limits(&self.q_max, "q_max")?,
            limits(&self.dq_max, "dq_max")?,
        );
        if (lo, hi, dq) == (model.q_min(), model.q_max(), model.dq_max()) {
            return Ok((code, model));
        }
        Ok((code, Box::new(Limited::new(model, lo, hi, dq))))
    }
}

/// Everything the header holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    pub controller: ControllerConfig,
    pub task: TaskConfig,
    pub params: Vec<Param>,
    /// The configured robot (`None`: the model each sample names).
    pub robot: Option<RobotRecord>,
    pub git_revision: String,
    pub servod_version: String,
}

/// Why a header could not be read.
#[derive(Debug, thiserror::Error)]
pub enum HeaderError {
    #[error("header key {0:?} is missing")]
    Missing(&'static str),
    #[error("header key {key:?} is invalid: {message}")]
    Invalid { key: &'static str, message: String },
    #[error(
        "recorded with {what} {found:?}; this servod reads {expected:?} (replay with the servod \
         of git revision in the header)"
    )]
    Version {
        what: &'static str,
        found: String,
        expected: String,
    },
}

fn pose_of(m: &Isometry3<f64>) -> Pose {
    let t = m.translation.vector;
    let q = m.rotation.quaternion().coords;
    Pose {
        t_m: [t.x, t.y, t.z],
        q_ijkw: [q.x, q.y, q.z, q.w],
    }
}

fn isometry_of(p: &Pose) -> Isometry3<f64> {
    let [i, j, k, w] = p.q_ijkw;
    Isometry3::from_parts(
        Translation3::new(p.t_m[0], p.t_m[1], p.t_m[2]),
        UnitQuaternion::new_unchecked(Quaternion::new(w, i, j, k)),
    )
}

fn kind_name(k: TaskKind) -> &'static str {
    match k {
        TaskKind::Ibvs => "ibvs",
        TaskKind::Pbvs => "pbvs",
    }
}

impl Header {
    pub fn new(controller: ControllerConfig, task: TaskConfig, params: Vec<Param>) -> Self {
        Self {
            controller,
            task,
            params,
            robot: None,
            git_revision: GIT_REVISION.into(),
            servod_version: env!("CARGO_PKG_VERSION").into(),
        }
    }

    /// The header of a run servoing a configured robot.
    pub fn with_robot(mut self, robot: Option<RobotRecord>) -> Self {
        self.robot = robot;
        self
    }

    /// The metadata map written into the file.
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let c = &self.controller;
        let controller = ControllerSettings {
            period_ns: c.period_ns,
            max_sample_age_ns: c.max_sample_age_ns,
            stale_frames: c.stale_frames,
            feature_prediction: c.prediction.name().into(),
            shaping: c.shaping.map(ShapingRecord::from),
            blend_s: c.blend_s,
            lockstep: c.lockstep,
            initial_scheme: c.initial_scheme.clone(),
        };
        let t = &self.task;
        let task = TaskSettings {
            kind: kind_name(t.kind).into(),
            e_m_c: pose_of(&t.e_m_c),
            cd_m_o: pose_of(&t.cd_m_o),
            min_visible_points: t.min_visible_points,
            visibility_constraints: t.visibility_constraints,
            eye_to_hand_constraints: t.eye_to_hand_constraints,
        };
        let mode = if c.lockstep { "lockstep" } else { "realtime" };
        [
            (key::RECORD_FORMAT, RECORD_FORMAT.to_string()),
            (key::PAYLOAD_FORMAT, shm_types::FORMAT_VERSION.to_string()),
            (key::SCHEME, c.initial_scheme.clone()),
            (key::PARAMETERS, json(&self.params)),
            (key::GIT_REVISION, self.git_revision.clone()),
            (key::SERVOD_VERSION, self.servod_version.clone()),
            (key::MODE, mode.to_string()),
            (key::CONTROLLER, json(&controller)),
            (key::TASK, json(&task)),
        ]
        .into_iter()
        .chain(self.robot.as_ref().map(|r| (key::ROBOT, json(r))))
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// Reads the metadata map back, checking the format versions.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, HeaderError> {
        let get = |k: &'static str| m.get(k).ok_or(HeaderError::Missing(k));
        let version = |k: &'static str, expected: String| -> Result<(), HeaderError> {
            let found = get(k)?;
            if *found != expected {
                return Err(HeaderError::Version {
                    what: k,
                    found: found.clone(),
                    expected,
                });
            }
            Ok(())
        };
        let format = get(key::RECORD_FORMAT)?;
        if format != RECORD_FORMAT && !READABLE_RECORD_FORMATS.contains(&format.as_str()) {
            return Err(HeaderError::Version {
                what: key::RECORD_FORMAT,
                found: format.clone(),
                expected: RECORD_FORMAT.into(),
            });
        }
        version(key::PAYLOAD_FORMAT, shm_types::FORMAT_VERSION.to_string())?;
        fn parse<T: serde::de::DeserializeOwned>(
            k: &'static str,
            s: &str,
        ) -> Result<T, HeaderError> {
            serde_json::from_str(s).map_err(|e| HeaderError::Invalid {
                key: k,
                message: e.to_string(),
            })
        }
        let c: ControllerSettings = parse(key::CONTROLLER, get(key::CONTROLLER)?)?;
        let t: TaskSettings = parse(key::TASK, get(key::TASK)?)?;
        let params: Vec<Param> = parse(key::PARAMETERS, get(key::PARAMETERS)?)?;
        let robot: Option<RobotRecord> = m
            .get(key::ROBOT)
            .map(|text| parse(key::ROBOT, text))
            .transpose()?;
        let kind = TaskKind::parse(&t.kind).ok_or_else(|| HeaderError::Invalid {
            key: key::TASK,
            message: format!("task kind {:?} is not one of {:?}", t.kind, TaskKind::NAMES),
        })?;
        let prediction = FeaturePrediction::parse(&c.feature_prediction).ok_or_else(|| {
            HeaderError::Invalid {
                key: key::CONTROLLER,
                message: format!(
                    "feature_prediction {:?} is not one of {:?}",
                    c.feature_prediction,
                    FeaturePrediction::NAMES
                ),
            }
        })?;
        Ok(Self {
            controller: ControllerConfig {
                period_ns: c.period_ns,
                max_sample_age_ns: c.max_sample_age_ns,
                stale_frames: c.stale_frames,
                prediction,
                shaping: c.shaping.map(ShapingLimits::from),
                blend_s: c.blend_s,
                lockstep: c.lockstep,
                initial_scheme: c.initial_scheme,
            },
            task: TaskConfig {
                kind,
                e_m_c: isometry_of(&t.e_m_c),
                cd_m_o: isometry_of(&t.cd_m_o),
                min_visible_points: t.min_visible_points,
                visibility_constraints: t.visibility_constraints,
                eye_to_hand_constraints: t.eye_to_hand_constraints,
            },
            params,
            robot,
            git_revision: get(key::GIT_REVISION)?.clone(),
            servod_version: get(key::SERVOD_VERSION)?.clone(),
        })
    }
}

/// JSON text of a header value (plain structs: serializing cannot fail).
fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|e| format!("\"unserializable: {e}\""))
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinematics::twist;

    #[test]
    fn the_header_round_trips_every_setting_bit_for_bit() {
        let controller = ControllerConfig {
            period_ns: 1_000_000,
            max_sample_age_ns: 20_000_000,
            stale_frames: 7,
            prediction: FeaturePrediction::None,
            shaping: Some(ShapingLimits::franka(0.5)),
            blend_s: 0.1 + 0.2,
            lockstep: false,
            initial_scheme: "classic".into(),
        };
        let task = TaskConfig {
            kind: TaskKind::Pbvs,
            cd_m_o: twist::pose([0.01, -1.0 / 3.0, 0.5], [0.1, -0.2, 0.3]),
            min_visible_points: 3,
            ..TaskConfig::default()
        };
        let params = vec![
            Param::from_config("classic", "lambda", &ParamValue::Number(1.0 / 7.0)),
            Param::from_config("classic", "interaction", &ParamValue::Choice("mean".into())),
        ];
        let h = Header::new(controller, task, params);
        let back = Header::from_metadata(&h.to_metadata()).expect("reads back");
        assert_eq!(back, h, "every setting survives the round trip");
        let bits = |m: &Isometry3<f64>| {
            let p = pose_of(m);
            (p.t_m.map(f64::to_bits), p.q_ijkw.map(f64::to_bits))
        };
        assert_eq!(
            bits(&back.task.cd_m_o),
            bits(&h.task.cd_m_o),
            "poses round-trip bit for bit"
        );
        assert_eq!(
            back.controller.blend_s.to_bits(),
            h.controller.blend_s.to_bits(),
            "blend_s round-trips bit for bit"
        );
    }

    fn panda_record() -> RobotRecord {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf");
        let text = std::fs::read_to_string(path).expect("the shipped Panda");
        let (base, tip) = ("panda_link0", "panda_link8");
        let robot = UrdfRobot::from_str(&text, base, tip).expect("the shipped Panda loads");
        let spec: RobotSpec = format!("urdf:{path}").parse().expect("spec");
        let links = (Some(base), Some(tip));
        RobotRecord::of(&spec, RobotCode::Urdf, links, Some(text), &robot)
    }

    #[test]
    fn a_urdf_robot_round_trips_and_rebuilds_from_the_header_alone() {
        let record = panda_record();
        let h = Header::new(ControllerConfig::default(), TaskConfig::default(), vec![])
            .with_robot(Some(record.clone()));
        let back = Header::from_metadata(&h.to_metadata()).expect("reads back");
        assert_eq!(back.robot.as_ref(), Some(&record), "the robot survives");
        let (code, model) = back.robot.expect("robot").rebuild().expect("rebuilds");
        assert_eq!(code, RobotCode::Urdf, "the URDF wire code");
        assert_eq!(model.dof(), 7, "the Panda's joints");
        let q = [0.1, -0.7, 0.2, -2.2, 0.1, 1.6, 0.7];
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf");
        let file = UrdfRobot::from_file(path, "panda_link0", "panda_link8").expect("file");
        assert_eq!(
            model.e_j_e(&q),
            file.e_j_e(&q),
            "the rebuilt model is the file's, bit for bit"
        );
        assert_eq!(model.q_max(), file.q_max(), "with the file's limits");
    }

    #[test]
    fn a_stored_urdf_that_does_not_match_its_hash_is_refused() {
        let mut record = panda_record();
        record.urdf = record.urdf.map(|t| t.replacen("0.333", "0.334", 1));
        let Err(err) = record.rebuild() else {
            panic!("an edited URDF must not rebuild");
        };
        assert!(
            err.to_string().contains("SHA-256"),
            "names the check: {err}"
        );
    }

    #[test]
    fn stored_limits_other_than_the_models_are_the_rebuilt_models() {
        let mut record = panda_record();
        record.q_max[6] = 2.0;
        let (_, model) = record.rebuild().expect("rebuilds");
        assert_eq!(model.q_max()[6], 2.0, "the recorded limit, not the file's");
    }

    #[test]
    fn a_servod_record_2_header_without_a_robot_still_reads() {
        let h = Header::new(ControllerConfig::default(), TaskConfig::default(), vec![]);
        let mut m = h.to_metadata();
        assert!(!m.contains_key(key::ROBOT), "no robot, no key");
        m.insert(key::RECORD_FORMAT.into(), "servod-record/2".into());
        let back = Header::from_metadata(&m).expect("an old recording reads");
        assert_eq!(back.robot, None, "no configured robot");
        m.insert(key::RECORD_FORMAT.into(), "servod-record/1".into());
        let err = Header::from_metadata(&m).expect_err("too old").to_string();
        assert!(err.contains("servod-record/1"), "names the version: {err}");
    }

    #[test]
    fn a_header_of_another_payload_format_is_refused_with_both_versions() {
        let h = Header::new(ControllerConfig::default(), TaskConfig::default(), vec![]);
        let mut m = h.to_metadata();
        m.insert(key::PAYLOAD_FORMAT.into(), "999".into());
        let err = Header::from_metadata(&m)
            .expect_err("other version")
            .to_string();
        assert!(err.contains("999"), "names the recorded version: {err}");
        m.remove(key::PAYLOAD_FORMAT);
        let err = Header::from_metadata(&m)
            .expect_err("missing key")
            .to_string();
        assert!(err.contains(key::PAYLOAD_FORMAT), "names the key: {err}");
    }
}
