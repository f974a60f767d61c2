//! `PlantConfig`: the typed configuration tree of the plant (robot, servo
//! timing, cameras, target, occluder), read from TOML with
//! `deny_unknown_fields` and checked once by `validate()`.
//!
//! `PlantConfig::default()` is the default scene: a Viper s850 at a fixed
//! initial configuration, its eye-in-hand camera seeing a 4-point square
//! target ~0.65 m away (slightly offset and rotated, so that servoing to
//! c*Mo = (0, 0, 0.5 m), θu = 0 is a meaningful task), no occluder, and an
//! eye-to-hand camera watching 30 markers around the flange.

use kinematics::{
    twist, Camera, Cartesian2d, Gantry6, PandaDh, Robot, RobotSpec, UrdfRobot, Viper850, MAX_DOF,
};
use serde::{Deserialize, Serialize};
use shm_types::{MAX_MARKERS, MAX_POINTS};

/// Default control period, s.
pub const DEFAULT_PERIOD_S: f64 = 0.001;
/// Default watchdog timeout, s.
pub const DEFAULT_WATCHDOG_S: f64 = 0.010;
/// Default side of the square target (and extent of the other layouts), m.
pub const DEFAULT_TARGET_SIZE_M: f64 = 0.2;
/// Default target position in the initial camera frame, m.
pub const DEFAULT_C_T_O_M: [f64; 3] = [0.03, 0.02, 0.65];
/// Default target orientation in the initial camera frame (θu), rad.
pub const DEFAULT_C_THETAU_O_RAD: [f64; 3] = [0.10, -0.10, 0.35];
/// Default initial joint positions of the Viper s850, rad: elbow bent,
/// wrist away from its singularity (q5 = 0); the flange is at
/// (0.71, 0, 0.65) m and the camera looks ahead and down (~54° below the
/// horizon). Smallest singular value of eJe there: 0.135.
pub const VIPER850_Q0_RAD: [f64; MAX_DOF] = [0.0, -1.2, 2.7, 0.0, 1.0, 0.0, 0.0];
/// Default initial joint positions of the gantry (m, m, m, rad, rad, rad).
pub const GANTRY6_Q0: [f64; MAX_DOF] = [0.0; MAX_DOF];
/// Default initial joint positions of the 2-D Cartesian robot, m.
pub const CARTESIAN2D_Q0_M: [f64; MAX_DOF] = [0.0; MAX_DOF];
/// Default eye-to-hand camera position in the base frame, m.
pub const DEFAULT_FIXED_CAMERA_POSITION_M: [f64; 3] = [1.5, -1.0, 1.0];
/// Default point the eye-to-hand camera looks at, base frame, m: the flange
/// of the Viper s850 at `VIPER850_Q0_RAD`.
pub const DEFAULT_FIXED_CAMERA_LOOK_AT_M: [f64; 3] = [0.71, 0.0, 0.65];
/// Default number of end-effector markers (Kermorgant 2014 §V: 30 dots).
pub const DEFAULT_N_MARKERS: usize = 30;

/// Why a configuration cannot be used. Each message names the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {error}")]
    Read { path: String, error: std::io::Error },
    #[error("invalid TOML config: {0}")]
    Parse(toml::de::Error),
    #[error("unknown robot {0:?}: use \"viper850\", \"gantry6\", \"cartesian2d\", \"panda_dh\" or \"urdf:FILE\"")]
    UnknownRobot(String),
    /// A `urdf:FILE` robot that does not load (file, links, limits). Not a
    /// `source`: the message already carries the cause, once.
    #[error("`robot`: {0}")]
    Robot(kinematics::RobotSpecError),
    #[error("`{key}` has {got} values, the robot has {want} joints")]
    Length {
        key: &'static str,
        got: usize,
        want: usize,
    },
    #[error("`{key}` must be finite")]
    NonFinite { key: &'static str },
    #[error("`{key}` must be > 0 (got {value})")]
    NotPositive { key: &'static str, value: f64 },
    #[error("joint {joint}: q_min ({q_min}) must be below q_max ({q_max})")]
    Limits {
        joint: usize,
        q_min: f64,
        q_max: f64,
    },
    #[error("joint {joint}: q0 = {q0} is outside [{q_min}, {q_max}]")]
    Q0OutOfLimits {
        joint: usize,
        q0: f64,
        q_min: f64,
        q_max: f64,
    },
    #[error("`{key}` = {got} is beyond the capacity of {max}")]
    TooMany {
        key: &'static str,
        got: usize,
        max: usize,
    },
    #[error("`{key}`: {why}")]
    Invalid {
        key: &'static str,
        why: &'static str,
    },
    #[error("`{key}` = {value} is outside [{min}, {max}] {unit}")]
    OutOfRange {
        key: &'static str,
        value: f64,
        min: f64,
        max: f64,
        unit: &'static str,
    },
}

impl From<kinematics::RobotSpecError> for ConfigError {
    fn from(e: kinematics::RobotSpecError) -> Self {
        Self::Robot(e)
    }
}

/// The whole plant configuration (one TOML file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Robot model: "viper850", "gantry6", "cartesian2d", "panda_dh", or a
    /// serial arm from its URDF as "urdf:FILE" with `base_link` and
    /// `tip_link` (the camera is mounted on the tip link).
    pub robot: String,
    /// Base link of a "urdf:FILE" robot.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base_link: Option<String>,
    /// Tip link of a "urdf:FILE" robot.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip_link: Option<String>,
    /// Integration period, s (1 kHz by default).
    pub period_s: f64,
    /// Watchdog: no fresh command for longer than this → zero velocity, s.
    pub watchdog_s: f64,
    /// Start in `Stopped` instead of `VelocityControl`.
    pub start_stopped: bool,
    /// Initial joint positions (rad or m), one per joint; absent: the model's default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q0: Option<Vec<f64>>,
    pub limits: LimitsConfig,
    pub camera: CameraConfig,
    pub target: TargetConfig,
    pub occluder: OccluderConfig,
    pub fixed_camera: FixedCameraConfig,
}

/// Per-joint overrides of the model's limits (absent: the model's values).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Lower hard limits, rad or m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_min: Option<Vec<f64>>,
    /// Upper hard limits, rad or m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_max: Option<Vec<f64>>,
    /// Maximum joint speeds, rad/s or m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dq_max: Option<Vec<f64>>,
}

/// Pinhole intrinsics (no distortion) and image size, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub px: f64,
    pub py: f64,
    pub u0: f64,
    pub v0: f64,
    pub width_px: f64,
    pub height_px: f64,
}

impl Intrinsics {
    pub fn from_camera(c: &Camera) -> Self {
        Self {
            px: c.px,
            py: c.py,
            u0: c.u0,
            v0: c.v0,
            width_px: c.width,
            height_px: c.height,
        }
    }

    pub fn camera(&self) -> Camera {
        Camera {
            px: self.px,
            py: self.py,
            u0: self.u0,
            v0: self.v0,
            width: self.width_px,
            height: self.height_px,
        }
    }

    pub fn wire(&self) -> shm_types::CameraIntrinsics {
        shm_types::CameraIntrinsics {
            px: self.px,
            py: self.py,
            u0: self.u0,
            v0: self.v0,
            width_px: self.width_px,
            height_px: self.height_px,
        }
    }

    fn validate(&self, key: &'static str) -> Result<(), ConfigError> {
        let v = [
            self.px,
            self.py,
            self.u0,
            self.v0,
            self.width_px,
            self.height_px,
        ];
        if !shm_types::all_finite(&v) {
            return Err(ConfigError::NonFinite { key });
        }
        if v[0] <= 0.0 || v[1] <= 0.0 || v[4] <= 0.0 || v[5] <= 0.0 {
            return Err(ConfigError::Invalid {
                key,
                why: "px, py, width_px, height_px must be > 0",
            });
        }
        Ok(())
    }
}

/// The eye-in-hand camera: eMc and intrinsics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Translation of eMc, m.
    pub e_t_c_m: [f64; 3],
    /// Rotation of eMc as θu, rad.
    pub e_thetau_c_rad: [f64; 3],
    pub intrinsics: Intrinsics,
}

impl Default for CameraConfig {
    fn default() -> Self {
        let e_m_c = Viper850::e_m_c_default();
        let t = e_m_c.translation.vector;
        let tu = twist::thetau(&e_m_c.rotation.to_rotation_matrix());
        Self {
            e_t_c_m: [t.x, t.y, t.z],
            e_thetau_c_rad: [tu.x, tu.y, tu.z],
            intrinsics: Intrinsics::from_camera(&Camera::viper_default()),
        }
    }
}

/// How the target points are laid out in the target plane (z = 0 of frame o).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetLayout {
    /// 4 corners of a square of side `size_m`.
    Square,
    /// `rows` × `cols` grid, `size_m` wide, square cells.
    Grid,
    /// `n_points` on a circle of diameter `size_m`.
    Ring,
}

/// The observed object: layout and pose cMo at the initial q.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetConfig {
    pub layout: TargetLayout,
    /// Square side, grid width or ring diameter, m.
    pub size_m: f64,
    /// Grid rows (layout "grid").
    pub rows: usize,
    /// Grid columns (layout "grid").
    pub cols: usize,
    /// Number of points (layout "ring").
    pub n_points: usize,
    /// Target position in the camera frame at the initial q, m.
    pub c_t_o_m: [f64; 3],
    /// Target orientation in the camera frame at the initial q (θu), rad.
    pub c_thetau_o_rad: [f64; 3],
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            layout: TargetLayout::Square,
            size_m: DEFAULT_TARGET_SIZE_M,
            rows: 3,
            cols: 4,
            n_points: 12,
            c_t_o_m: DEFAULT_C_T_O_M,
            c_thetau_o_rad: DEFAULT_C_THETAU_O_RAD,
        }
    }
}

impl TargetConfig {
    /// Number of points the layout produces.
    pub fn point_count(&self) -> usize {
        match self.layout {
            TargetLayout::Square => 4,
            TargetLayout::Grid => self.rows * self.cols,
            TargetLayout::Ring => self.n_points,
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let n = self.point_count();
        if n == 0 {
            return Err(ConfigError::Invalid {
                key: "target",
                why: "the layout has no point",
            });
        }
        if n > MAX_POINTS {
            return Err(ConfigError::TooMany {
                key: "target points",
                got: n,
                max: MAX_POINTS,
            });
        }
        if self.layout == TargetLayout::Grid && (self.rows < 2 || self.cols < 2) {
            return Err(ConfigError::Invalid {
                key: "target.rows/cols",
                why: "a grid needs ≥ 2 × 2",
            });
        }
        positive("target.size_m", self.size_m)?;
        finite3("target.c_t_o_m", &self.c_t_o_m)?;
        finite3("target.c_thetau_o_rad", &self.c_thetau_o_rad)
    }
}

/// A spherical occluder, fixed in the target frame or moving back and forth
/// on a segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OccluderConfig {
    pub enabled: bool,
    /// Sphere radius, m.
    pub radius_m: f64,
    /// Position (target frame o), m; the start of the motion when `o_p_end_m` is set.
    pub o_p_start_m: [f64; 3],
    /// Other end of the segment (target frame), m; absent: fixed occluder.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub o_p_end_m: Option<[f64; 3]>,
    /// Time for start → end → start, s.
    pub period_s: f64,
}

impl Default for OccluderConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            radius_m: 0.03,
            o_p_start_m: [-0.15, 0.0, -0.3],
            o_p_end_m: None,
            period_s: 4.0,
        }
    }
}

impl OccluderConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        positive("occluder.radius_m", self.radius_m)?;
        positive("occluder.period_s", self.period_s)?;
        finite3("occluder.o_p_start_m", &self.o_p_start_m)?;
        match &self.o_p_end_m {
            Some(p) => finite3("occluder.o_p_end_m", p),
            None => Ok(()),
        }
    }
}

/// The eye-to-hand camera fixed in the base frame, watching markers on the
/// end effector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixedCameraConfig {
    pub enabled: bool,
    /// Camera centre in the base frame f, m.
    pub position_m: [f64; 3],
    /// Point of the base frame on the optical axis, m (image "down" is −z of f).
    pub look_at_m: [f64; 3],
    pub intrinsics: Intrinsics,
    /// Marker positions in the end-effector frame, m; absent: 30 markers on
    /// three rings around the flange.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_p_markers_m: Option<Vec<[f64; 3]>>,
}

impl Default for FixedCameraConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            position_m: DEFAULT_FIXED_CAMERA_POSITION_M,
            look_at_m: DEFAULT_FIXED_CAMERA_LOOK_AT_M,
            intrinsics: Intrinsics::from_camera(&Camera::viper_default()),
            e_p_markers_m: None,
        }
    }
}

impl FixedCameraConfig {
    /// The markers in the e frame: the configured ones or the default rings.
    pub fn markers(&self) -> Vec<[f64; 3]> {
        self.e_p_markers_m.clone().unwrap_or_else(default_markers)
    }

    fn validate(&self) -> Result<(), ConfigError> {
        finite3("fixed_camera.position_m", &self.position_m)?;
        finite3("fixed_camera.look_at_m", &self.look_at_m)?;
        self.intrinsics.validate("fixed_camera.intrinsics")?;
        let dx = self.look_at_m[0] - self.position_m[0];
        let dy = self.look_at_m[1] - self.position_m[1];
        if dx.hypot(dy) < 1e-6 {
            return Err(ConfigError::Invalid {
                key: "fixed_camera.look_at_m",
                why: "the optical axis must not be vertical",
            });
        }
        let m = self.markers();
        if m.len() > MAX_MARKERS {
            return Err(ConfigError::TooMany {
                key: "fixed_camera.e_p_markers_m",
                got: m.len(),
                max: MAX_MARKERS,
            });
        }
        if !m.iter().all(|p| shm_types::all_finite(p)) {
            return Err(ConfigError::NonFinite {
                key: "fixed_camera.e_p_markers_m",
            });
        }
        Ok(())
    }
}

/// 30 markers: three rings of 10 around the flange axis (e frame z), radius
/// 0.06 m, at z = −0.06, −0.03, 0 m.
pub fn default_markers() -> Vec<[f64; 3]> {
    let per_ring = DEFAULT_N_MARKERS / 3;
    (0..DEFAULT_N_MARKERS)
        .map(|k| {
            let ring = (k / per_ring) as f64;
            let a = 2.0 * std::f64::consts::PI * (k % per_ring) as f64 / per_ring as f64;
            [0.06 * a.cos(), 0.06 * a.sin(), -0.06 + 0.03 * ring]
        })
        .collect()
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            robot: "viper850".to_string(),
            base_link: None,
            tip_link: None,
            period_s: DEFAULT_PERIOD_S,
            watchdog_s: DEFAULT_WATCHDOG_S,
            start_stopped: false,
            q0: None,
            limits: LimitsConfig::default(),
            camera: CameraConfig::default(),
            target: TargetConfig::default(),
            occluder: OccluderConfig::default(),
            fixed_camera: FixedCameraConfig::default(),
        }
    }
}

/// A robot model chosen by name, with its limits.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotModel {
    Viper850(Viper850),
    Gantry6(Gantry6),
    Cartesian2d(Cartesian2d),
    PandaDh(PandaDh),
    /// A serial chain read from a URDF file.
    Urdf(Box<UrdfRobot>),
}

impl RobotModel {
    /// The model a configuration names: a built-in name, or `urdf:FILE`
    /// with its base and tip links (read here: call at start-up).
    pub fn load(name: &str, base: Option<&str>, tip: Option<&str>) -> Result<Self, ConfigError> {
        let Some(path) = name.strip_prefix(kinematics::spec::URDF_PREFIX) else {
            if let Some(key) = [("base_link", base), ("tip_link", tip)]
                .iter()
                .find_map(|(key, v)| v.is_some().then_some(*key))
            {
                return Err(ConfigError::Invalid {
                    key,
                    why: "applies to a `robot = \"urdf:FILE\"` only",
                });
            }
            return Self::by_name(name);
        };
        let spec = RobotSpec::Urdf(path.into());
        let need = |link: Option<&str>, role| {
            link.map(str::to_owned)
                .ok_or_else(|| kinematics::RobotSpecError::MissingLink {
                    spec: spec.to_string(),
                    role,
                })
        };
        let (base, tip) = (need(base, "base")?, need(tip, "tip")?);
        let robot = UrdfRobot::from_file(path, &base, &tip).map_err(|source| {
            kinematics::RobotSpecError::Urdf {
                spec: spec.to_string(),
                source,
            }
        })?;
        Ok(Self::Urdf(Box::new(robot)))
    }

    /// The model named in a configuration, with the model's own limits.
    pub fn by_name(name: &str) -> Result<Self, ConfigError> {
        match name {
            "viper850" => Ok(Self::Viper850(Viper850::default())),
            "gantry6" => Ok(Self::Gantry6(Gantry6::default())),
            "cartesian2d" => Ok(Self::Cartesian2d(Cartesian2d::default())),
            "panda_dh" => Ok(Self::PandaDh(PandaDh::default())),
            other => Err(ConfigError::UnknownRobot(other.to_string())),
        }
    }

    pub fn robot(&self) -> &dyn Robot {
        match self {
            Self::Viper850(r) => r,
            Self::Gantry6(r) => r,
            Self::Cartesian2d(r) => r,
            Self::PandaDh(r) => r,
            Self::Urdf(r) => r.as_ref(),
        }
    }

    /// Wire code of the model.
    pub fn code(&self) -> shm_types::RobotCode {
        match self {
            Self::Viper850(_) => shm_types::RobotCode::ViperS850,
            Self::Gantry6(_) => shm_types::RobotCode::Gantry6,
            Self::Cartesian2d(_) => shm_types::RobotCode::Cartesian2d,
            Self::PandaDh(_) => shm_types::RobotCode::PandaDh,
            Self::Urdf(_) => shm_types::RobotCode::Urdf,
        }
    }

    /// The model's default initial joint positions.
    pub fn default_q0(&self) -> [f64; MAX_DOF] {
        match self {
            Self::Viper850(_) => VIPER850_Q0_RAD,
            Self::Gantry6(_) => GANTRY6_Q0,
            Self::Cartesian2d(_) => CARTESIAN2D_Q0_M,
            Self::PandaDh(_) => kinematics::panda_dh::Q_READY,
            // Zero where the limits allow it, else mid-range.
            Self::Urdf(r) => std::array::from_fn(|i| {
                let (lo, hi) = (r.q_min[i], r.q_max[i]);
                if (lo..=hi).contains(&0.0) {
                    0.0
                } else {
                    0.5 * (lo + hi)
                }
            }),
        }
    }

    /// Replaces the limits and maximum speeds.
    pub fn set_limits(
        &mut self,
        q_min: [f64; MAX_DOF],
        q_max: [f64; MAX_DOF],
        dq_max: [f64; MAX_DOF],
    ) {
        let (a, b, c) = match self {
            Self::Viper850(r) => (&mut r.q_min, &mut r.q_max, &mut r.dq_max),
            Self::Gantry6(r) => (&mut r.q_min, &mut r.q_max, &mut r.dq_max),
            Self::Cartesian2d(r) => (&mut r.q_min, &mut r.q_max, &mut r.dq_max),
            Self::PandaDh(r) => (&mut r.q_min, &mut r.q_max, &mut r.dq_max),
            Self::Urdf(r) => (&mut r.q_min, &mut r.q_max, &mut r.dq_max),
        };
        *a = q_min;
        *b = q_max;
        *c = dq_max;
    }
}

/// The resolved joint set-up: model with overridden limits, and q0.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSetup {
    pub model: RobotModel,
    pub dof: usize,
    pub q0: [f64; MAX_DOF],
}

impl PlantConfig {
    /// Parses a TOML text (unknown keys are errors) and validates it.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: Self = toml::from_str(text).map_err(ConfigError::Parse)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and validates a TOML file (a relative `urdf:` path in it is
    /// taken from the file's directory).
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
            path: path.display().to_string(),
            error,
        })?;
        let mut cfg: Self = toml::from_str(&text).map_err(ConfigError::Parse)?;
        // A `urdf:` path in the file is taken from the file's directory.
        if let Some(dir) = path.parent() {
            cfg.robot = kinematics::spec::relative_to_file(&cfg.robot, dir);
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// The configuration as TOML (for `--print-config` and tests).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every value; the plant assumes a validated configuration.
    pub fn validate(&self) -> Result<(), ConfigError> {
        within("period_s", self.period_s, PERIOD_S_RANGE, "s")?;
        within("watchdog_s", self.watchdog_s, WATCHDOG_S_RANGE, "s")?;
        if self.watchdog_s < self.period_s {
            return Err(ConfigError::Invalid {
                key: "watchdog_s",
                why: "must be at least one period (period_s), or every step trips it",
            });
        }
        self.joints()?;
        finite3("camera.e_t_c_m", &self.camera.e_t_c_m)?;
        finite3("camera.e_thetau_c_rad", &self.camera.e_thetau_c_rad)?;
        self.camera.intrinsics.validate("camera.intrinsics")?;
        self.target.validate()?;
        if self.occluder.enabled {
            self.occluder.validate()?;
        }
        if self.fixed_camera.enabled {
            self.fixed_camera.validate()?;
        }
        Ok(())
    }

    /// Resolves the robot model, its limit overrides and q0.
    pub fn joints(&self) -> Result<JointSetup, ConfigError> {
        let mut model = RobotModel::load(
            &self.robot,
            self.base_link.as_deref(),
            self.tip_link.as_deref(),
        )?;
        let r = model.robot();
        let dof = r.dof();
        let q_min = per_joint("limits.q_min", &self.limits.q_min, r.q_min(), dof)?;
        let q_max = per_joint("limits.q_max", &self.limits.q_max, r.q_max(), dof)?;
        let dq_max = per_joint("limits.dq_max", &self.limits.dq_max, r.dq_max(), dof)?;
        let q0 = per_joint("q0", &self.q0, model.default_q0(), dof)?;
        for i in 0..dof {
            if q_min[i] >= q_max[i] {
                return Err(ConfigError::Limits {
                    joint: i + 1,
                    q_min: q_min[i],
                    q_max: q_max[i],
                });
            }
            within("limits.dq_max", dq_max[i], DQ_MAX_RANGE, "rad/s or m/s")?;
            if q0[i] < q_min[i] || q0[i] > q_max[i] {
                return Err(ConfigError::Q0OutOfLimits {
                    joint: i + 1,
                    q0: q0[i],
                    q_min: q_min[i],
                    q_max: q_max[i],
                });
            }
        }
        model.set_limits(q_min, q_max, dq_max);
        Ok(JointSetup { model, dof, q0 })
    }
}

/// A per-joint vector: the override (exactly `dof` finite values) or the
/// model's default; entries beyond `dof` are zero.
fn per_joint(
    key: &'static str,
    value: &Option<Vec<f64>>,
    default: [f64; MAX_DOF],
    dof: usize,
) -> Result<[f64; MAX_DOF], ConfigError> {
    let mut out = [0.0; MAX_DOF];
    match value {
        None => out[..dof].copy_from_slice(&default[..dof]),
        Some(v) if v.len() != dof => {
            return Err(ConfigError::Length {
                key,
                got: v.len(),
                want: dof,
            });
        }
        Some(v) => out[..dof].copy_from_slice(v),
    }
    if !shm_types::all_finite(&out) {
        return Err(ConfigError::NonFinite { key });
    }
    Ok(out)
}

/// Range of `period_s`, s (10 µs to 1 s).
pub const PERIOD_S_RANGE: (f64, f64) = (1e-5, 1.0);
/// Range of `watchdog_s`, s (1 ms to 1 s: a longer watchdog keeps the arm
/// moving that long after the daemon died).
pub const WATCHDOG_S_RANGE: (f64, f64) = (1e-3, 1.0);
/// Range of each `limits.dq_max`, rad/s or m/s.
pub const DQ_MAX_RANGE: (f64, f64) = (1e-6, 100.0);

/// A finite value within `[min, max]`.
fn within(
    key: &'static str,
    value: f64,
    (min, max): (f64, f64),
    unit: &'static str,
) -> Result<(), ConfigError> {
    if !value.is_finite() {
        return Err(ConfigError::NonFinite { key });
    }
    if !(min..=max).contains(&value) {
        return Err(ConfigError::OutOfRange {
            key,
            value,
            min,
            max,
            unit,
        });
    }
    Ok(())
}

fn positive(key: &'static str, value: f64) -> Result<(), ConfigError> {
    if !value.is_finite() {
        return Err(ConfigError::NonFinite { key });
    }
    if value <= 0.0 {
        return Err(ConfigError::NotPositive { key, value });
    }
    Ok(())
}

fn finite3(key: &'static str, v: &[f64; 3]) -> Result<(), ConfigError> {
    if shm_types::all_finite(v) {
        Ok(())
    } else {
        Err(ConfigError::NonFinite { key })
    }
}

#[cfg(test)]
mod bounds_tests {
    use super::*;

    #[test]
    fn an_unbounded_watchdog_period_or_speed_is_refused_naming_the_key() {
        for (key, text) in [
            ("watchdog_s", "watchdog_s = 1e300\n"),
            ("period_s", "period_s = 1e300\n"),
            ("watchdog_s", "period_s = 0.01\nwatchdog_s = 0.001\n"),
            (
                "limits.dq_max",
                "[limits]\ndq_max = [1e300, 1, 1, 1, 1, 1]\n",
            ),
        ] {
            let e = PlantConfig::from_toml_str(text).expect_err(text);
            assert!(e.to_string().contains(key), "{text:?}: {e}");
        }
        PlantConfig::from_toml_str("watchdog_s = 0.25\nperiod_s = 0.1\n").expect("in range");
    }
}
