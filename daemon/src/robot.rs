//! The robot servod servoes when its configuration names one (`robot`,
//! `base_link`, `tip_link`): loaded once at start-up, together with what a
//! recording stores of it (`record::header::RobotRecord`: the spec, the
//! URDF document itself and its SHA-256, the limits), so that `servod
//! replay` rebuilds the same model without the file.

use crate::record::header::RobotRecord;
use kinematics::nalgebra::Isometry3;
use kinematics::{Jacobian, JointKind, Robot, MAX_DOF, MAX_LINK_FRAMES};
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

/// A model with other limits than its own: a recording's, or (narrower)
/// a configuration's. Everything else is the model's.
pub struct Limited {
    inner: Box<dyn Robot>,
    q_min: [f64; MAX_DOF],
    q_max: [f64; MAX_DOF],
    dq_max: [f64; MAX_DOF],
}

impl Limited {
    pub fn new(
        inner: Box<dyn Robot>,
        q_min: [f64; MAX_DOF],
        q_max: [f64; MAX_DOF],
        dq_max: [f64; MAX_DOF],
    ) -> Self {
        Self {
            inner,
            q_min,
            q_max,
            dq_max,
        }
    }
}

impl Robot for Limited {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn joint_kind(&self, i: usize) -> JointKind {
        self.inner.joint_kind(i)
    }
    fn q_min(&self) -> [f64; MAX_DOF] {
        self.q_min
    }
    fn q_max(&self) -> [f64; MAX_DOF] {
        self.q_max
    }
    fn dq_max(&self) -> [f64; MAX_DOF] {
        self.dq_max
    }
    fn f_m_e(&self, q: &[f64; MAX_DOF]) -> Isometry3<f64> {
        self.inner.f_m_e(q)
    }
    fn f_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        self.inner.f_j_e(q)
    }
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        self.inner.e_j_e(q)
    }
    fn link_frames(
        &self,
        q: &[f64; MAX_DOF],
        out: &mut [Isometry3<f64>; MAX_LINK_FRAMES],
    ) -> usize {
        self.inner.link_frames(q, out)
    }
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
}
