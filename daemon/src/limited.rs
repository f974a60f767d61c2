//! `Limited`: a robot model with its joint limits narrowed (the configured
//! limits, or those a recording stores).

use kinematics::nalgebra::Isometry3;
use kinematics::{Jacobian, JointKind, Robot, MAX_DOF, MAX_LINK_FRAMES};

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
    kinematics::limits_from_fields!();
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
