//! The daemon's configuration file (TOML): every setting and every scheme
//! parameter, one typed tree with `deny_unknown_fields`, validated once.
//! Command-line flags override the file; the file overrides the defaults.

use crate::controller::{ControllerConfig, DIMS};
pub use crate::param_value::ParamValue;
use crate::record::header::RobotRecord;
use crate::robot::{with_limits, ConfiguredRobot, LimitsConfig, RobotError};
use kinematics::twist;
use kinematics::{Robot, RobotSpec, RobotSpecError, UrdfRobot};
use serde::Deserialize;
use servo::prediction::FeaturePrediction;
use servo::registry::Registry;
use servo::shaping::ShapingLimits;
use servo::task::{TaskConfig, TaskKind};
use shm_types::RobotCode;
use std::collections::BTreeMap;

/// The whole file. Every key is optional; absent keys keep their default.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Service namespace.
    pub namespace: Option<String>,
    /// Scheme active at start.
    pub scheme: Option<String>,
    /// Main task: "ibvs" or "pbvs".
    pub task: Option<String>,
    pub lockstep: Option<bool>,
    /// Real-time timing: "locked" (tick on the plant's samples, deadline as
    /// fallback) or "clock" (own deadlines).
    pub timing: Option<String>,
    /// Locked: how to wait for the samples, "hybrid[:US]" (the event, and a
    /// busy-poll across the instant the next sample is due), "event" or
    /// "spin" (busy-poll).
    pub sample_wait: Option<String>,
    /// Locked: fallback deadline this long after the next sample is due, µs.
    pub lock_slack_us: Option<u64>,
    pub period_us: Option<u64>,
    pub max_sample_age_ms: Option<f64>,
    /// Missed camera frames after which a camera sample stating its frame
    /// period is stale (1..=100, default 3).
    pub stale_frames: Option<u32>,
    /// Between camera frames: "joint" (features moved with the camera's
    /// motion since the exposure) or "none" (held).
    pub feature_prediction: Option<String>,
    pub blend_s: Option<f64>,
    pub log_level: Option<String>,
    /// Robot servoed: a built-in model (`viper850`, …) or `urdf:FILE`;
    /// absent: the model each joint sample names.
    pub robot: Option<String>,
    /// Base and tip links of a `urdf:FILE` robot.
    pub base_link: Option<String>,
    pub tip_link: Option<String>,
    /// Narrower limits of the configured robot (the plant's `[limits]` keys).
    #[serde(default)]
    pub limits: LimitsConfig,
    #[serde(default)]
    pub rt: RtConfig,
    #[serde(default)]
    pub camera: CameraMount,
    #[serde(default)]
    pub target: DesiredPose,
    #[serde(default)]
    pub constraints: ConstraintConfig,
    #[serde(default)]
    pub shaping: ShapingConfig,
    /// `[schemes.<name>]` tables: parameter = number, or = "choice".
    #[serde(default)]
    pub schemes: BTreeMap<String, BTreeMap<String, ParamValue>>,
}

/// Real-time options.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtConfig {
    pub priority: Option<i32>,
    pub cpu: Option<usize>,
    pub lock_memory: Option<bool>,
    pub spin_us: Option<u64>,
}

/// End-effector → camera transform eMc.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMount {
    pub e_t_c_m: Option<[f64; 3]>,
    pub e_thetau_c_rad: Option<[f64; 3]>,
}

/// Desired pose of the target in the camera frame, c*Mo.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesiredPose {
    pub cd_t_o_m: Option<[f64; 3]>,
    pub cd_thetau_o_rad: Option<[f64; 3]>,
}

/// Which constrained features the fusion / weighted schemes see.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintConfig {
    pub visibility: Option<bool>,
    pub eye_to_hand: Option<bool>,
    pub min_visible_points: Option<usize>,
}

/// Acceleration and jerk limits on the law's q̇ (`[shaping]`): `profile`
/// `"franka"` (Franka's published FR3 limits) or `"custom"` (the lists),
/// scaled by `share`; per-joint `acceleration_rad_s2` and `jerk_rad_s3`
/// lists (one value: every joint) override the profile's. `"off"` (the
/// default) shapes nothing, whatever the other keys say (they are still
/// checked).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapingConfig {
    pub profile: Option<String>,
    pub share: Option<f64>,
    pub acceleration_rad_s2: Option<Vec<f64>>,
    pub jerk_rad_s3: Option<Vec<f64>>,
}

/// Shaping profiles (`[shaping] profile`, `--shaping`).
pub const SHAPING_PROFILES: [&str; 3] = ["off", "franka", "custom"];

impl ShapingConfig {
    /// The limits, or `None` without shaping; problems go to `bad`.
    fn resolve(&self, bad: &mut impl FnMut(&str, String)) -> Option<ShapingLimits> {
        let profile = self.profile.as_deref().unwrap_or("off");
        let share = self.share.unwrap_or(1.0);
        if !(share.is_finite() && share > 0.0 && share <= 1.0) {
            bad("shaping.share", format!("{share} is outside (0, 1]"));
        }
        let custom = profile == "custom";
        let a = per_joint(
            "shaping.acceleration_rad_s2",
            &self.acceleration_rad_s2,
            custom,
            bad,
        );
        let j = per_joint("shaping.jerk_rad_s3", &self.jerk_rad_s3, custom, bad);
        let mut limits = match profile {
            "off" => return None,
            "franka" | "custom" => ShapingLimits::franka(1.0),
            other => {
                bad(
                    "shaping.profile",
                    format!("{other:?} is not one of {SHAPING_PROFILES:?}"),
                );
                return None;
            }
        };
        if let Some(a) = a {
            limits.acceleration = a;
        }
        if let Some(j) = j {
            limits.jerk = j;
        }
        for v in limits.acceleration.iter_mut().chain(limits.jerk.iter_mut()) {
            *v *= share;
        }
        Some(limits)
    }
}

/// A per-joint list of positive limits: 1 value (every joint) or up to
/// `MAX_DOF`, the last one repeated for the joints after it. `None` when
/// absent (an error when `required`) or refused.
fn per_joint(
    key: &str,
    list: &Option<Vec<f64>>,
    required: bool,
    bad: &mut impl FnMut(&str, String),
) -> Option<[f64; servo::MAX_DOF]> {
    let Some(list) = list else {
        if required {
            bad(key, "is required with profile = \"custom\"".into());
        }
        return None;
    };
    if list.is_empty() || list.len() > servo::MAX_DOF {
        bad(
            key,
            format!("has {} values; give 1 ..= {}", list.len(), servo::MAX_DOF),
        );
        return None;
    }
    if let Some(v) = list.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
        bad(key, format!("{v} must be finite and > 0"));
        return None;
    }
    let last = list[list.len() - 1];
    Some(core::array::from_fn(|i| {
        list.get(i).copied().unwrap_or(last)
    }))
}

/// One problem found in a file, with the key it is about.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigProblem {
    pub key: String,
    pub message: String,
}

impl core::fmt::Display for ConfigProblem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

/// Reads and parses a file; syntax errors and unknown keys come back as
/// problems that name the key (serde's message does). A relative `urdf:`
/// path in the file is taken from the file's directory.
pub fn load(path: &std::path::Path) -> Result<DaemonConfig, Vec<ConfigProblem>> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        vec![ConfigProblem {
            key: path.display().to_string(),
            message: e.to_string(),
        }]
    })?;
    let mut cfg = parse(&text)?;
    // A `urdf:` path in the file is taken from the file's directory.
    if let (Some(robot), Some(dir)) = (&mut cfg.robot, path.parent()) {
        *robot = kinematics::spec::relative_to_file(robot, dir);
    }
    Ok(cfg)
}

pub fn parse(text: &str) -> Result<DaemonConfig, Vec<ConfigProblem>> {
    toml::from_str(text).map_err(|e| {
        let key = e
            .span()
            .map(|s| format!("line {}", line_of(text, s.start)))
            .unwrap_or_default();
        vec![ConfigProblem {
            key,
            message: e.message().to_string(),
        }]
    })
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].lines().count().max(1)
}

/// Everything the daemon needs, resolved and checked.
#[derive(Debug, Clone)]
pub struct Resolved {
    pub namespace: String,
    pub controller: ControllerConfig,
    pub task: TaskConfig,
    pub rt: crate::rt::options::RtOptions,
    pub spin_us: u64,
    pub timing: crate::rt::timing::Timing,
    pub lock_slack_ns: u64,
    pub log_level: String,
    /// (scheme, parameter, value) to apply after the registry is built.
    pub params: Vec<(String, String, ParamValue)>,
    /// The configured robot (`None`: the model each sample names).
    pub robot: Option<RobotChoice>,
}

/// A robot named by the configuration, parsed but not yet read.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotChoice {
    pub spec: RobotSpec,
    pub base_link: Option<String>,
    pub tip_link: Option<String>,
    /// Overrides of the model's limits (checked against it when loaded).
    pub limits: LimitsConfig,
}

impl RobotChoice {
    /// The wire code the plant of this robot publishes.
    pub fn code(&self) -> RobotCode {
        match &self.spec {
            RobotSpec::Urdf(_) => RobotCode::Urdf,
            RobotSpec::Builtin("gantry6") => RobotCode::Gantry6,
            RobotSpec::Builtin("cartesian2d") => RobotCode::Cartesian2d,
            RobotSpec::Builtin("panda_dh") => RobotCode::PandaDh,
            RobotSpec::Builtin(_) => RobotCode::ViperS850,
        }
    }

    /// Reads the model (a URDF file is read and parsed here, once: call at
    /// start-up) with the configured limits, the wire code its plant
    /// publishes, and what a recording stores of it (the URDF document
    /// itself included).
    pub fn load(&self) -> Result<ConfiguredRobot, RobotError> {
        let (base, tip) = (self.base_link.as_deref(), self.tip_link.as_deref());
        let (model, urdf): (Box<dyn Robot>, _) = match &self.spec {
            RobotSpec::Urdf(path) => {
                let spec = self.spec.to_string();
                let urdf_error = |source| RobotSpecError::Urdf {
                    spec: spec.clone(),
                    source,
                };
                let text = std::fs::read_to_string(path).map_err(|source| {
                    urdf_error(kinematics::UrdfError::Io {
                        path: path.clone(),
                        source,
                    })
                })?;
                let missing = |role| RobotSpecError::MissingLink {
                    spec: spec.clone(),
                    role,
                };
                let base = base.ok_or_else(|| missing("base"))?;
                let tip = tip.ok_or_else(|| missing("tip"))?;
                let robot = UrdfRobot::from_str(&text, base, tip).map_err(urdf_error)?;
                (Box::new(robot), Some(text))
            }
            RobotSpec::Builtin(_) => (self.spec.load(base, tip)?, None),
        };
        let model = with_limits(model, &self.limits).map_err(|source| RobotError::Limits {
            spec: self.spec.to_string(),
            source,
        })?;
        let code = self.code();
        let record = RobotRecord::of(&self.spec, code, (base, tip), urdf, model.as_ref());
        Ok(ConfiguredRobot {
            code,
            model,
            record,
        })
    }

    /// The model again, for a 3D view of the arm (the recorder's, the
    /// bridge's): read once more at start-up, labelled as the flags name it.
    pub fn load_arm(&self) -> Result<servod_schemas::scene::ConfiguredArm, RobotError> {
        let loaded = self.load()?;
        Ok(servod_schemas::scene::ConfiguredArm::new(
            loaded.code,
            loaded.model,
            &self.spec.to_string(),
            self.base_link.as_deref(),
            self.tip_link.as_deref(),
        ))
    }
}

impl DaemonConfig {
    /// Checks every value and key; returns all problems at once.
    pub fn resolve(&self) -> Result<Resolved, Vec<ConfigProblem>> {
        let mut problems = Vec::new();
        let mut bad = |key: &str, message: String| {
            problems.push(ConfigProblem {
                key: key.to_string(),
                message,
            })
        };
        let namespace = self
            .namespace
            .clone()
            .unwrap_or_else(|| shm_types::services::DEFAULT_NAMESPACE.into());
        if let Err(e) = shm_types::ServiceNames::new(&namespace) {
            bad("namespace", e.to_string());
        }
        let period_us = self.period_us.unwrap_or(1000);
        if !(100..=1_000_000).contains(&period_us) {
            bad(
                "period_us",
                format!("{period_us} is outside [100, 1000000] µs"),
            );
        }
        let age = self.max_sample_age_ms.unwrap_or(20.0);
        if !(age.is_finite() && age > 0.0 && age <= MAX_SAMPLE_AGE_MS) {
            bad(
                "max_sample_age_ms",
                format!("{age} is outside (0, {MAX_SAMPLE_AGE_MS}] ms"),
            );
        }
        let stale_frames = self
            .stale_frames
            .unwrap_or(crate::controller::DEFAULT_STALE_FRAMES);
        if !(1..=MAX_STALE_FRAMES).contains(&stale_frames) {
            bad(
                "stale_frames",
                format!("{stale_frames} is outside [1, {MAX_STALE_FRAMES}] frames"),
            );
        }
        let prediction_name = self
            .feature_prediction
            .clone()
            .unwrap_or_else(|| "joint".into());
        let prediction = FeaturePrediction::parse(&prediction_name).unwrap_or_else(|| {
            bad(
                "feature_prediction",
                format!(
                    "{prediction_name:?} is not one of {:?}",
                    FeaturePrediction::NAMES
                ),
            );
            FeaturePrediction::Joint
        });
        let shaping = self.shaping.resolve(&mut bad);
        let blend_s = self.blend_s.unwrap_or(0.1);
        if !(blend_s.is_finite() && (0.0..=10.0).contains(&blend_s)) {
            bad("blend_s", format!("{blend_s} is outside [0, 10] s"));
        }
        let task_name = self.task.clone().unwrap_or_else(|| "ibvs".into());
        let kind = TaskKind::parse(&task_name).unwrap_or_else(|| {
            bad(
                "task",
                format!("{task_name:?} is not one of {:?}", TaskKind::NAMES),
            );
            TaskKind::Ibvs
        });
        let mut task = TaskConfig {
            kind,
            ..TaskConfig::default()
        };
        let e_tu = self.camera.e_thetau_c_rad.unwrap_or([0.0; 3]);
        check_thetau("camera.e_thetau_c_rad", &e_tu, &mut bad);
        if let Some(t) = self.camera.e_t_c_m {
            check_translation("camera.e_t_c_m", &t, MAX_MOUNT_M, &mut bad);
        }
        if self.camera.e_t_c_m.is_some() || self.camera.e_thetau_c_rad.is_some() {
            let t = self.camera.e_t_c_m.unwrap_or([0.0; 3]);
            task.e_m_c = twist::pose(t, e_tu);
        }
        if self.target.cd_thetau_o_rad.is_some() && self.target.cd_t_o_m.is_none() {
            bad(
                "target.cd_thetau_o_rad",
                "is set without target.cd_t_o_m: a desired rotation needs its desired \
                 translation (give both)"
                    .into(),
            );
        }
        let cd_t = self.target.cd_t_o_m.unwrap_or([0.0, 0.0, 0.5]);
        let min_z = crate::plausible::MIN_TARGET_DEPTH_M;
        if !(cd_t.iter().all(|v| v.is_finite()) && cd_t[2] >= min_z) {
            bad(
                "target.cd_t_o_m",
                format!(
                    "{cd_t:?} must be finite with z ≥ {min_z} m (target in front of the camera)"
                ),
            );
        } else {
            check_translation("target.cd_t_o_m", &cd_t, MAX_SCENE_M, &mut bad);
        }
        let cd_tu = self.target.cd_thetau_o_rad.unwrap_or([0.0; 3]);
        check_thetau("target.cd_thetau_o_rad", &cd_tu, &mut bad);
        task.cd_m_o = twist::pose(cd_t, cd_tu);
        task.visibility_constraints = self.constraints.visibility.unwrap_or(true);
        task.eye_to_hand_constraints = self.constraints.eye_to_hand.unwrap_or(true);
        task.min_visible_points = self.constraints.min_visible_points.unwrap_or(0);
        if task.min_visible_points > shm_types::MAX_POINTS {
            bad(
                "constraints.min_visible_points",
                format!(
                    "{} is outside 0..={} (0 = all points)",
                    task.min_visible_points,
                    shm_types::MAX_POINTS
                ),
            );
        }
        if let Some(p) = self.rt.priority {
            if !(1..=99).contains(&p) {
                bad("rt.priority", format!("{p} is outside 1..=99"));
            }
        }
        if let Some(cpu) = self.rt.cpu {
            let n = configured_cpus();
            if cpu >= n {
                bad(
                    "rt.cpu",
                    format!("{cpu} is outside 0..={} (this machine has {n} CPUs)", n - 1),
                );
            }
        }
        let spin_us = self.rt.spin_us.unwrap_or(0);
        if spin_us >= period_us {
            bad(
                "rt.spin_us",
                format!("{spin_us} µs must be shorter than the period ({period_us} µs)"),
            );
        }
        let log_level = self.log_level.clone().unwrap_or_else(|| "info".into());
        if !LOG_LEVELS.contains(&log_level.as_str()) {
            bad(
                "log_level",
                format!("{log_level:?} is not one of {LOG_LEVELS:?} (RUST_LOG takes filters)"),
            );
        }
        let (timing, lock_slack_ns) = self.timing(period_us, &mut bad);
        let robot = self.robot(&mut bad);
        let scheme = self.scheme.clone().unwrap_or_else(|| "hold".into());
        let params = check_schemes(&self.schemes, &scheme, &mut problems);
        if !problems.is_empty() {
            return Err(problems);
        }
        Ok(Resolved {
            namespace,
            controller: ControllerConfig {
                period_ns: period_us * 1000,
                max_sample_age_ns: (age * 1e6) as u64,
                stale_frames,
                prediction,
                shaping,
                blend_s,
                lockstep: self.lockstep.unwrap_or(false),
                initial_scheme: scheme,
            },
            task,
            rt: crate::rt::options::RtOptions {
                priority: self.rt.priority,
                cpu: self.rt.cpu,
                lock_memory: self.rt.lock_memory.unwrap_or(false),
            },
            spin_us,
            timing,
            lock_slack_ns,
            log_level,
            params,
            robot,
        })
    }

    /// Resolves `robot`, `base_link` and `tip_link` (the links only with a
    /// `urdf:FILE` robot; whether they exist is checked when it is loaded).
    fn robot(&self, bad: &mut impl FnMut(&str, String)) -> Option<RobotChoice> {
        let Some(text) = &self.robot else {
            for (key, value) in [("base_link", &self.base_link), ("tip_link", &self.tip_link)] {
                if value.is_some() {
                    bad(key, "applies to a `robot = \"urdf:FILE\"` only".into());
                }
            }
            if !self.limits.is_empty() {
                bad(
                    "limits",
                    "applies to a configured robot: set `robot` (the limits narrow its model's)"
                        .into(),
                );
            }
            return None;
        };
        let spec = match text.parse::<RobotSpec>() {
            Ok(spec) => spec,
            Err(e) => {
                bad("robot", e.to_string());
                return None;
            }
        };
        let is_urdf = matches!(spec, RobotSpec::Urdf(_));
        for (key, value) in [("base_link", &self.base_link), ("tip_link", &self.tip_link)] {
            match (is_urdf, value) {
                (true, None) => bad(key, format!("robot {text:?} needs its {key}")),
                (false, Some(_)) => bad(
                    key,
                    format!("robot {text:?} is built in: {key} applies to urdf:FILE robots only"),
                ),
                _ => {}
            }
        }
        Some(RobotChoice {
            spec,
            base_link: self.base_link.clone(),
            tip_link: self.tip_link.clone(),
            limits: self.limits.clone(),
        })
    }
}

/// Default of `timing` (see BENCHMARKS.md, "Locked to the plant").
pub const DEFAULT_TIMING: &str = "locked";
/// Default of `sample_wait`: the event, and a spin of at most two 50 µs
/// windows per period (≤ 10 % of a core) that saves the event's wake-up
/// (BENCHMARKS.md, "Locked to the plant").
pub const DEFAULT_SAMPLE_WAIT: &str = "hybrid";

impl DaemonConfig {
    /// Resolves `timing`, `sample_wait` and `lock_slack_us` (default: half a period).
    fn timing(
        &self,
        period_us: u64,
        bad: &mut impl FnMut(&str, String),
    ) -> (crate::rt::timing::Timing, u64) {
        use crate::rt::timing::Timing;
        let name = self.timing.as_deref().unwrap_or(DEFAULT_TIMING);
        let wait = self.sample_wait.as_deref().unwrap_or(DEFAULT_SAMPLE_WAIT);
        let timing = Timing::parse(name, "event").unwrap_or_else(|| {
            bad(
                "timing",
                format!("{name:?} is not one of {:?}", Timing::NAMES),
            );
            Timing::Clock
        });
        let timing = match (timing, Timing::parse("locked", wait)) {
            (Timing::Locked(_), Some(t)) => t,
            (t, Some(_)) => t,
            (t, None) => {
                bad(
                    "sample_wait",
                    format!("{wait:?} is not one of {:?}", Timing::WAITS),
                );
                t
            }
        };
        if let Timing::Locked(crate::rt::timing::SampleWait::Hybrid { window_ns }) = timing {
            if window_ns > period_us * 500 {
                bad(
                    "sample_wait",
                    format!(
                        "the hybrid window {} µs is longer than half a period ({} µs)",
                        window_ns / 1000,
                        period_us / 2
                    ),
                );
            }
        }
        let slack_us = self.lock_slack_us.unwrap_or(period_us / 2);
        // The tick's window is one period of servod's own grid: the
        // deadline falls at most a period after the sample's instant.
        if slack_us == 0 || slack_us >= period_us {
            bad(
                "lock_slack_us",
                format!(
                    "{slack_us} is outside [1, {}] µs (below one period: servod's \
                     deadline is at most a period after the sample is due)",
                    period_us.saturating_sub(1)
                ),
            );
        }
        (timing, slack_us * 1000)
    }
}

/// Largest staleness threshold, ms: beyond it staleness would never trip.
pub const MAX_SAMPLE_AGE_MS: f64 = 10_000.0;
/// Largest `stale_frames`.
pub const MAX_STALE_FRAMES: u32 = 100;
/// Largest camera mount offset from the flange, m.
pub const MAX_MOUNT_M: f64 = 10.0;
/// Largest desired target distance, m (the daemon's plausible scene).
pub const MAX_SCENE_M: f64 = crate::plausible::MAX_SCENE_M;
/// Values `log_level` accepts.
pub const LOG_LEVELS: [&str; 5] = ["error", "warn", "info", "debug", "trace"];

/// CPUs the machine has (not only those this process may use).
fn configured_cpus() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
    usize::try_from(n).unwrap_or(1).max(1)
}

/// θu: finite, |θu| ≤ π.
fn check_thetau(key: &str, tu: &[f64; 3], bad: &mut impl FnMut(&str, String)) {
    let angle = tu.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(angle.is_finite() && angle <= core::f64::consts::PI) {
        bad(
            key,
            format!("{tu:?}: |θu| must be finite and at most π rad (180°)"),
        );
    }
}

/// A translation: finite, every component within ±`max_m`.
fn check_translation(key: &str, t: &[f64; 3], max_m: f64, bad: &mut impl FnMut(&str, String)) {
    if !t.iter().all(|v| v.is_finite() && v.abs() <= max_m) {
        bad(
            key,
            format!("{t:?}: every component must be finite and within ±{max_m} m"),
        );
    }
}

/// Checks the scheme name and every `[schemes.*]` key against the laws'
/// parameter tables (on a scratch registry, so nothing is half-applied).
fn check_schemes(
    schemes: &BTreeMap<String, BTreeMap<String, ParamValue>>,
    initial: &str,
    problems: &mut Vec<ConfigProblem>,
) -> Vec<(String, String, ParamValue)> {
    let mut registry = Registry::new(DIMS);
    if registry.index_of(initial).is_none() {
        problems.push(ConfigProblem {
            key: "scheme".into(),
            message: format!(
                "unknown scheme {initial:?}; available: {}",
                registry.names_joined()
            ),
        });
    }
    let mut out = Vec::new();
    for (scheme, table) in schemes {
        let Some(i) = registry.index_of(scheme) else {
            problems.push(ConfigProblem {
                key: format!("schemes.{scheme}"),
                message: format!("unknown scheme; available: {}", registry.names_joined()),
            });
            continue;
        };
        for (name, value) in table {
            let params = registry.get_mut(i).params_mut();
            let result = match value {
                ParamValue::Number(v) => params.set(name, *v),
                ParamValue::Choice(c) => params.set_choice(name, c),
            };
            match result {
                Ok(()) => out.push((scheme.clone(), name.clone(), value.clone())),
                Err(e) => {
                    let key = format!("schemes.{scheme}.{name}");
                    let mut message = String::new();
                    let _ = e.describe(&key, params, &mut message);
                    problems.push(ConfigProblem { key, message });
                }
            }
        }
        if let Err(v) = crate::relations::check(scheme, registry.get(i).params()) {
            let prefix = format!("schemes.{scheme}.");
            let mut message = String::new();
            let _ = v.describe(&prefix, &mut message);
            let key = format!("{prefix}{}", v.relation.lesser);
            problems.push(ConfigProblem { key, message });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_are_errors_naming_the_key() {
        let err = parse("namespace = \"a\"\nperiod = 3\n").expect_err("unknown key");
        assert!(
            err[0].message.contains("period"),
            "names the key: {:?}",
            err
        );
        let err = parse("[rt]\npriotity = 3\n").expect_err("typo in a table");
        assert!(
            err[0].message.contains("priotity"),
            "names the key: {:?}",
            err
        );
    }

    #[test]
    fn every_bad_value_is_reported_with_its_key() {
        let cfg = parse(
            "period_us = 5\nscheme = \"warp\"\n[schemes.classic]\nlambda = -1\nzeta = 2\n\
             [schemes.nosuch]\nx = 1\n",
        )
        .expect("parses");
        let problems = cfg.resolve().expect_err("invalid values");
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        for k in [
            "period_us",
            "scheme",
            "schemes.classic.lambda",
            "schemes.classic.zeta",
            "schemes.nosuch",
        ] {
            assert!(keys.contains(&k), "problem for {k} expected in {keys:?}");
        }
    }

    #[test]
    fn the_issue_12_bounds_are_refused_naming_each_key() {
        let cfg = parse(
            "max_sample_age_ms = 1e300\nlog_level = \"garbage\"\nperiod_us = 1000\n\
             [rt]\nspin_us = 5000\ncpu = 100000\n\
             [camera]\ne_t_c_m = [nan, 0.0, 0.0]\ne_thetau_c_rad = [4.0, 0.0, 0.0]\n\
             [target]\ncd_t_o_m = [0.0, 0.0, 1e300]\ncd_thetau_o_rad = [0.0, inf, 0.0]\n\
             [constraints]\nmin_visible_points = 1000\n",
        )
        .expect("parses");
        let problems = cfg.resolve().expect_err("every value is out of bounds");
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        for k in [
            "max_sample_age_ms",
            "log_level",
            "rt.spin_us",
            "rt.cpu",
            "camera.e_t_c_m",
            "camera.e_thetau_c_rad",
            "target.cd_t_o_m",
            "target.cd_thetau_o_rad",
            "constraints.min_visible_points",
        ] {
            assert!(
                keys.contains(&k),
                "problem for {k} expected in {problems:?}"
            );
        }
    }

    #[test]
    fn cross_parameter_mistakes_are_refused_naming_both_keys() {
        let cases = [
            (
                "[target]\ncd_t_o_m = [0.0, 0.0, 1e-300]\n",
                "target.cd_t_o_m",
                &["0.01 m"][..],
            ),
            (
                "[target]\ncd_thetau_o_rad = [0.0, 0.0, 0.3]\n",
                "target.cd_thetau_o_rad",
                &["target.cd_t_o_m"][..],
            ),
            (
                "[schemes.fusion]\ne_0 = 0.5\ne_1 = 0.3\n",
                "schemes.fusion.e_0",
                &["schemes.fusion.e_1", "0.5", "0.3"][..],
            ),
            (
                "[schemes.weighted]\nrho_joint = 0.1\nrho_a_joint = 0.2\n",
                "schemes.weighted.rho_a_joint",
                &["schemes.weighted.rho_joint"][..],
            ),
            (
                "[schemes.weighted]\ngain = \"adaptive\"\nlambda = 0.5\nlambda_inf = 2.0\n",
                "schemes.weighted.lambda_inf",
                &["schemes.weighted.lambda", "adaptive"][..],
            ),
        ];
        for (text, key, mentions) in cases {
            let problems = parse(text).expect("parses").resolve().expect_err("refused");
            let p = problems
                .iter()
                .find(|p| p.key == key)
                .unwrap_or_else(|| panic!("{key} named for {text:?}: {problems:?}"));
            for m in mentions {
                assert!(p.message.contains(m), "{key}: {:?} mentions {m}", p.message);
            }
        }
        let ok = parse("[target]\ncd_t_o_m = [0.0, 0.0, 0.3]\ncd_thetau_o_rad = [0.0, 0.0, 0.3]\n")
            .expect("parses")
            .resolve();
        assert!(ok.is_ok(), "both given, in front: accepted");
    }

    #[test]
    fn robot_keys_are_checked_naming_each_key() {
        let problems = parse("robot = \"urdf:arm.urdf\"\n")
            .expect("parses")
            .resolve()
            .expect_err("a URDF robot without links");
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(keys, ["base_link", "tip_link"], "{problems:?}");
        let problems = parse("robot = \"viper850\"\ntip_link = \"tool0\"\n")
            .expect("parses")
            .resolve()
            .expect_err("a link for a built-in robot");
        assert_eq!(problems[0].key, "tip_link", "{problems:?}");
        let problems = parse("robot = \"kuka\"\n")
            .expect("parses")
            .resolve()
            .expect_err("an unknown robot");
        assert_eq!(problems[0].key, "robot", "{problems:?}");
        assert!(problems[0].message.contains("urdf:FILE"), "{problems:?}");
    }

    #[test]
    fn a_urdf_robot_loads_from_its_file_with_the_urdf_wire_code() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf");
        let text = format!(
            "robot = \"urdf:{path}\"\nbase_link = \"panda_link0\"\ntip_link = \"panda_link8\"\n"
        );
        let r = parse(&text).expect("parses").resolve().expect("valid");
        let loaded = r.robot.clone().expect("configured").load().expect("loads");
        assert_eq!(
            loaded.code,
            RobotCode::Urdf,
            "a URDF plant publishes RobotCode::Urdf"
        );
        assert_eq!(loaded.model.dof(), 7, "the Panda has seven joints");
        let record = &loaded.record;
        let file = std::fs::read_to_string(path).expect("the shipped URDF");
        assert_eq!(
            record.urdf.as_deref(),
            Some(file.as_str()),
            "the record keeps the URDF document"
        );
        assert_eq!(
            record.urdf_sha256.as_deref().map(str::len),
            Some(64),
            "and its SHA-256 in hex"
        );
        assert_eq!(record.q_max.len(), 7, "and the seven joints' limits");
        let bad = RobotChoice {
            tip_link: Some("panda_hand_typo".into()),
            ..r_choice(path)
        };
        let Err(err) = bad.load() else {
            panic!("an unknown tip link must be refused");
        };
        let err = err.to_string();
        assert!(err.contains("panda_hand_typo"), "names the link: {err}");
    }

    #[test]
    fn the_shipped_panda_file_names_its_urdf_from_its_own_directory() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join("robots/panda/servod.toml");
        let r = load(&path)
            .expect("robots/panda/servod.toml parses")
            .resolve()
            .expect("and is valid");
        let loaded = r
            .robot
            .expect("it names the Panda")
            .load()
            .expect("its relative urdf: path is read from the file's directory");
        assert_eq!(loaded.model.dof(), 7, "the Panda's seven joints");
        let t = r.task.e_m_c.translation.vector;
        assert_eq!(
            [t.x, t.y, t.z],
            [0.0, 0.07, 0.03],
            "the shipped camera mount eMc"
        );
    }

    #[test]
    fn limit_overrides_narrow_the_configured_robot_and_need_one() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf");
        let text = format!(
            "robot = \"urdf:{path}\"\nbase_link = \"panda_link0\"\ntip_link = \"panda_link8\"\n\
             [limits]\nq_max = [2.0, 1.7, 2.8, -0.1, 2.8, 3.7, 2.5]\n"
        );
        let r = parse(&text).expect("parses").resolve().expect("valid");
        let loaded = r.robot.expect("configured").load().expect("narrower loads");
        assert_eq!(loaded.model.q_max()[6], 2.5, "the narrowed q7");
        assert_eq!(loaded.record.q_max[6], 2.5, "recorded as servoed");
        let wide = text.replace("2.5]", "3.5]");
        let Err(err) = parse(&wide)
            .expect("parses")
            .resolve()
            .expect("valid")
            .robot
            .expect("robot")
            .load()
        else {
            panic!("a wider limit must be refused");
        };
        let err = err.to_string();
        assert!(
            err.contains("limits.q_max") && err.contains("joint 7"),
            "{err}"
        );
        let problems = parse("[limits]\nq_min = [0.0]\n")
            .expect("parses")
            .resolve()
            .expect_err("limits without a robot");
        assert_eq!(problems[0].key, "limits", "{problems:?}");
    }

    fn r_choice(path: &str) -> RobotChoice {
        RobotChoice {
            spec: format!("urdf:{path}").parse().expect("spec"),
            base_link: Some("panda_link0".into()),
            tip_link: Some("panda_link8".into()),
            limits: Default::default(),
        }
    }

    #[test]
    fn valid_scheme_parameters_resolve() {
        let cfg = parse(
            "scheme = \"classic\"\n[schemes.classic]\nlambda = 1.5\ninteraction = \"mean\"\n",
        )
        .expect("parses");
        let r = cfg.resolve().expect("valid");
        assert_eq!(r.params.len(), 2, "both parameters kept");
        assert_eq!(r.controller.initial_scheme, "classic");
    }

    #[test]
    fn timing_defaults_to_locked_and_bad_timing_keys_are_named() {
        use crate::rt::timing::{SampleWait, Timing};
        let r = parse("").expect("parses").resolve().expect("valid");
        assert_eq!(
            r.timing,
            Timing::Locked(SampleWait::Hybrid {
                window_ns: crate::rt::timing::DEFAULT_HYBRID_WINDOW_NS
            }),
            "default timing"
        );
        assert_eq!(r.lock_slack_ns, 500_000, "half a 1 ms period");
        let r = parse("timing = \"clock\"\n").expect("parses").resolve();
        assert_eq!(r.expect("valid").timing, Timing::Clock, "clock");
        let r = parse("sample_wait = \"spin\"\n").expect("parses").resolve();
        assert_eq!(
            r.expect("valid").timing,
            Timing::Locked(SampleWait::Spin),
            "locked, spinning"
        );
        let r = parse("sample_wait = \"hybrid:40\"\n")
            .expect("parses")
            .resolve();
        assert_eq!(
            r.expect("valid").timing,
            Timing::Locked(SampleWait::Hybrid { window_ns: 40_000 }),
            "locked, spinning 40 µs around the due instant"
        );
        let problems = parse("sample_wait = \"hybrid:600\"\n")
            .expect("parses")
            .resolve()
            .expect_err("a window over half the period");
        assert_eq!(problems[0].key, "sample_wait", "{problems:?}");
        let cfg = parse("timing = \"pll\"\nsample_wait = \"futex\"\nlock_slack_us = 0\n")
            .expect("parses");
        let problems = cfg.resolve().expect_err("invalid timing");
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        for k in ["timing", "sample_wait", "lock_slack_us"] {
            assert!(keys.contains(&k), "problem for {k} expected in {keys:?}");
        }
    }

    #[test]
    fn multirate_keys_default_and_bad_values_are_named() {
        use servo::prediction::FeaturePrediction;
        let r = parse("").expect("parses").resolve().expect("valid");
        assert_eq!(r.controller.stale_frames, 3, "default K");
        assert_eq!(
            r.controller.prediction,
            FeaturePrediction::Joint,
            "predicting"
        );
        assert_eq!(r.controller.shaping, None, "no shaping by default");
        let r = parse("feature_prediction = \"none\"\nstale_frames = 5\n")
            .expect("parses")
            .resolve()
            .expect("valid");
        assert_eq!(
            (r.controller.prediction, r.controller.stale_frames),
            (FeaturePrediction::None, 5),
            "both read"
        );
        let problems = parse("feature_prediction = \"kalman\"\nstale_frames = 0\n")
            .expect("parses")
            .resolve()
            .expect_err("invalid");
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(keys, ["stale_frames", "feature_prediction"], "{problems:?}");
    }

    #[test]
    fn shaping_profiles_give_franka_limits_or_the_lists_and_bad_lists_are_named() {
        let r = parse("[shaping]\nprofile = \"franka\"\nshare = 0.5\n")
            .expect("parses")
            .resolve()
            .expect("valid");
        let l = r.controller.shaping.expect("shaping on");
        assert_eq!(
            (l.acceleration[6], l.jerk[0]),
            (5.0, 2500.0),
            "half of 10 and 5000"
        );
        let text = "[shaping]\nprofile = \"custom\"\nacceleration_rad_s2 = [1.0, 2.0]\n\
                    jerk_rad_s3 = [100.0]\n";
        let l = parse(text).expect("parses").resolve().expect("valid");
        let l = l.controller.shaping.expect("shaping on");
        assert_eq!(
            l.acceleration,
            [1.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0],
            "last repeated"
        );
        assert_eq!(l.jerk, [100.0; 7], "one value: every joint");
        let off = parse("[shaping]\nacceleration_rad_s2 = [1.0]\n")
            .expect("parses")
            .resolve()
            .expect("valid");
        assert_eq!(off.controller.shaping, None, "profile off: no shaping");
        let bad = "[shaping]\nprofile = \"custom\"\nacceleration_rad_s2 = [1.0, -1.0]\n\
                   share = 2.0\n";
        let problems = parse(bad).expect("parses").resolve().expect_err("invalid");
        let keys: Vec<&str> = problems.iter().map(|p| p.key.as_str()).collect();
        for k in [
            "shaping.share",
            "shaping.acceleration_rad_s2",
            "shaping.jerk_rad_s3",
        ] {
            assert!(keys.contains(&k), "problem for {k} expected in {keys:?}");
        }
        let problems = parse("[shaping]\nprofile = \"ur5\"\n")
            .expect("parses")
            .resolve()
            .expect_err("unknown profile");
        assert_eq!(problems[0].key, "shaping.profile", "{problems:?}");
    }
}
