//! The robot servod servoes when its configuration names one (`robot`,
//! `base_link`, `tip_link`): loaded once at start-up, together with what a
//! recording stores of it (`record::header::RobotRecord`: the spec, the
//! URDF document itself and its SHA-256, the limits), so that `servod
//! replay` rebuilds the same model without the file.

pub use crate::limited::Limited;
use crate::record::header::RobotRecord;
use kinematics::{Robot, MAX_DOF};
use shm_types::RobotCode;

/// The configured robot, loaded.
pub struct ConfiguredRobot {
    /// The wire code its plant publishes (a sample of another is a
    /// `model-mismatch`).
    pub code: RobotCode,
    pub model: Box<dyn Robot>,
    /// What a recording stores of it.
    pub record: RobotRecord,
}

/// Overrides of the configured model's limits (`[limits]`, the keys and
/// units of the plant's own `[limits]`): one value per joint, rad or m,
/// rad/s or m/s. Absent: the model's.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsConfig {
    pub q_min: Option<Vec<f64>>,
    pub q_max: Option<Vec<f64>>,
    pub dq_max: Option<Vec<f64>>,
}

impl LimitsConfig {
    pub fn is_empty(&self) -> bool {
        self.q_min.is_none() && self.q_max.is_none() && self.dq_max.is_none()
    }
}

/// Limits that cannot be the configured model's.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimitError {
    #[error("`{key}` has {got} values, the robot has {want} joints")]
    Length {
        key: &'static str,
        got: usize,
        want: usize,
    },
    #[error("`{key}`: joint {joint} is not finite")]
    NonFinite { key: &'static str, joint: usize },
    #[error(
        "`{key}`: joint {joint} = {value} is wider than the model's {model}: a configuration \
         may narrow a robot's limits, never widen them"
    )]
    Wider {
        key: &'static str,
        joint: usize,
        value: f64,
        model: f64,
    },
    #[error("`limits.dq_max`: joint {joint} = {value} must be > 0")]
    NotPositive { joint: usize, value: f64 },
    #[error("joint {joint}: q_min ({q_min}) must be below q_max ({q_max})")]
    Empty {
        joint: usize,
        q_min: f64,
        q_max: f64,
    },
}

/// Whether a model's limits are hardware limits that a configuration may
/// only narrow. The papers' gantry and 2-D robot have none: their limits
/// are each experiment's (Marchand 1996's and Kermorgant 2011's tables
/// differ), the defaults only a starting point.
pub fn has_hard_limits(robot: &dyn Robot) -> bool {
    !matches!(robot.name(), "gantry6" | "cartesian2d")
}

/// `robot` with the overrides applied (the model itself when there are
/// none): each given vector has one finite value per joint, within the
/// model's limits unless the model has none, and q_min < q_max.
pub fn with_limits(
    robot: Box<dyn Robot>,
    limits: &LimitsConfig,
) -> Result<Box<dyn Robot>, LimitError> {
    if limits.is_empty() {
        return Ok(robot);
    }
    let n = robot.dof();
    let hard = has_hard_limits(robot.as_ref());
    // `narrower(value, model)`: the override keeps inside the model's range.
    let pick = |key: &'static str,
                v: &Option<Vec<f64>>,
                model: [f64; MAX_DOF],
                narrower: fn(f64, f64) -> bool|
     -> Result<[f64; MAX_DOF], LimitError> {
        let Some(v) = v else { return Ok(model) };
        if v.len() != n {
            return Err(LimitError::Length {
                key,
                got: v.len(),
                want: n,
            });
        }
        let mut out = model;
        for (i, &x) in v.iter().enumerate() {
            if !x.is_finite() {
                return Err(LimitError::NonFinite { key, joint: i + 1 });
            }
            if hard && model[i].is_finite() && !narrower(x, model[i]) {
                return Err(LimitError::Wider {
                    key,
                    joint: i + 1,
                    value: x,
                    model: model[i],
                });
            }
            out[i] = x;
        }
        Ok(out)
    };
    let q_min = pick("limits.q_min", &limits.q_min, robot.q_min(), |x, m| x >= m)?;
    let q_max = pick("limits.q_max", &limits.q_max, robot.q_max(), |x, m| x <= m)?;
    let dq_max = pick("limits.dq_max", &limits.dq_max, robot.dq_max(), |x, m| {
        x <= m
    })?;
    for i in 0..n {
        if dq_max[i] <= 0.0 {
            return Err(LimitError::NotPositive {
                joint: i + 1,
                value: dq_max[i],
            });
        }
        if q_min[i] >= q_max[i] {
            return Err(LimitError::Empty {
                joint: i + 1,
                q_min: q_min[i],
                q_max: q_max[i],
            });
        }
    }
    Ok(Box::new(Limited::new(robot, q_min, q_max, dq_max)))
}

/// Why the configured robot cannot be loaded (servod exits 2).
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error(transparent)]
    Spec(#[from] kinematics::RobotSpecError),
    #[error("robot `{spec}`: {source}")]
    Limits {
        spec: String,
        #[source]
        source: LimitError,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinematics::Viper850;

    #[test]
    fn a_limited_model_has_the_given_limits_and_the_models_kinematics() {
        let viper = Viper850::default();
        let mut lo = viper.q_min;
        lo[1] = -1.0;
        let limited = Limited::new(Box::new(viper.clone()), lo, viper.q_max, viper.dq_max);
        assert_eq!(limited.q_min(), lo, "the given lower limits");
        assert_eq!(limited.q_max(), viper.q_max, "the given upper limits");
        let q = [0.1, -0.9, 2.5, 0.2, 0.8, 0.3, 0.0];
        assert_eq!(limited.e_j_e(&q), viper.e_j_e(&q), "the model's eJe");
        assert_eq!(limited.f_m_e(&q), viper.f_m_e(&q), "the model's fMe");
        assert_eq!(limited.name(), "viper850", "the model's name");
    }

    fn viper_with(limits: LimitsConfig) -> Result<Box<dyn Robot>, LimitError> {
        with_limits(Box::new(Viper850::default()), &limits)
    }

    #[test]
    fn narrower_limits_are_the_models_and_wider_ones_are_refused_naming_the_joint() {
        let viper = Viper850::default();
        let mut hi = viper.q_max[..6].to_vec();
        hi[2] = 2.0;
        let r = viper_with(LimitsConfig {
            q_max: Some(hi.clone()),
            ..LimitsConfig::default()
        })
        .expect("narrower is fine");
        assert_eq!(r.q_max()[2], 2.0, "the narrowed limit");
        assert_eq!(r.q_min(), viper.q_min, "the others are the model's");
        hi[2] = 5.0;
        let err = viper_with(LimitsConfig {
            q_max: Some(hi),
            ..LimitsConfig::default()
        })
        .err()
        .expect("wider is refused");
        assert!(
            matches!(
                err,
                LimitError::Wider {
                    key: "limits.q_max",
                    joint: 3,
                    ..
                }
            ),
            "{err}"
        );
        let mut dq = viper.dq_max[..6].to_vec();
        dq[0] *= 2.0;
        let err = viper_with(LimitsConfig {
            dq_max: Some(dq),
            ..LimitsConfig::default()
        })
        .err()
        .expect("faster is refused");
        assert!(matches!(err, LimitError::Wider { joint: 1, .. }), "{err}");
    }

    #[test]
    fn bad_override_vectors_get_named_errors() {
        let short = LimitsConfig {
            q_min: Some(vec![0.0; 3]),
            ..LimitsConfig::default()
        };
        let err = viper_with(short).err().expect("3 values for 6 joints");
        assert_eq!(
            err,
            LimitError::Length {
                key: "limits.q_min",
                got: 3,
                want: 6
            }
        );
        let viper = Viper850::default();
        let mut lo = viper.q_min[..6].to_vec();
        lo[4] = f64::NAN;
        let err = viper_with(LimitsConfig {
            q_min: Some(lo.clone()),
            ..LimitsConfig::default()
        })
        .err()
        .expect("NaN");
        assert!(
            matches!(err, LimitError::NonFinite { joint: 5, .. }),
            "{err}"
        );
        lo[4] = viper.q_max[4];
        let err = viper_with(LimitsConfig {
            q_min: Some(lo),
            ..LimitsConfig::default()
        })
        .err()
        .expect("empty range");
        assert!(matches!(err, LimitError::Empty { joint: 5, .. }), "{err}");
    }

    #[test]
    fn the_papers_gantry_may_be_given_wider_limits_than_its_defaults() {
        let g = kinematics::Gantry6::default();
        let mut hi = g.q_max[..6].to_vec();
        hi[5] = 2.0 * g.q_max[5].abs() + 1.0;
        let r = with_limits(
            Box::new(g),
            &LimitsConfig {
                q_max: Some(hi.clone()),
                ..LimitsConfig::default()
            },
        )
        .expect("the gantry has no hardware limits");
        assert_eq!(r.q_max()[5], hi[5], "the experiment's limit");
    }
}
