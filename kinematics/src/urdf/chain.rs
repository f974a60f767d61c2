//! The precomputed serial chain and its allocation-free evaluation.
//!
//! Built once at load: each actuated joint keeps its origin (the pose of
//! the joint frame in the frame of the previous actuated joint's child
//! link, with every fixed joint in between folded in) and its unit axis in
//! the joint frame; the fixed joints after the last actuated joint fold
//! into `tip`. Evaluating at q is then a product of `dof` origins and joint
//! motions, fixed-size nalgebra only:
//!
//! fMe = O₁ M₁(q₁) O₂ M₂(q₂) … Oₙ Mₙ(qₙ) · tip,
//!
//! with Mᵢ a rotation of qᵢ about the axis (revolute, continuous) or a
//! translation of qᵢ along it (prismatic), as URDF defines the child link
//! frame of a joint.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::robot::{e_j_e_from_f_j_e, Jacobian, JointKind};
use crate::MAX_DOF;

/// One actuated joint of the chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ChainJoint {
    /// Joint frame in the previous joint's child frame (or in the base),
    /// at zero joint position, with the fixed joints before it folded in.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    pub kind: JointKind,
}

impl ChainJoint {
    /// The motion Mᵢ(q) of the joint's child frame in its joint frame.
    fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
        }
    }
}

/// The chain from the base link to the tip link.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Chain {
    pub dof: usize,
    /// Entries beyond `dof` are unused (identity origin, z axis).
    pub joints: [ChainJoint; MAX_DOF],
    /// Tip link in the last actuated joint's child frame.
    pub tip: Isometry3<f64>,
}

/// Joint axes and origins along the chain, in the base frame, and fMe.
pub(crate) struct Frames {
    /// Axis of joint i in the base frame.
    pub z: [Vector3<f64>; MAX_DOF],
    /// Origin of joint i's frame in the base frame.
    pub p: [Vector3<f64>; MAX_DOF],
    pub f_m_e: Isometry3<f64>,
}

impl Chain {
    /// An empty chain (no joint) ending at `tip`.
    pub fn new(tip: Isometry3<f64>) -> Self {
        let unused = ChainJoint {
            origin: Isometry3::identity(),
            axis: Vector3::z_axis(),
            kind: JointKind::Revolute,
        };
        Self {
            dof: 0,
            joints: [unused; MAX_DOF],
            tip,
        }
    }

    /// Frames of every joint at q (entries of q beyond `dof` ignored).
    pub fn frames(&self, q: &[f64; MAX_DOF]) -> Frames {
        let mut z = [Vector3::zeros(); MAX_DOF];
        let mut p = [Vector3::zeros(); MAX_DOF];
        let mut f_m_i = Isometry3::identity();
        for (i, (joint, qi)) in self.joints[..self.dof].iter().zip(q).enumerate() {
            f_m_i *= joint.origin;
            z[i] = f_m_i.rotation * joint.axis.into_inner();
            p[i] = f_m_i.translation.vector;
            f_m_i *= joint.motion(*qi);
        }
        Frames {
            z,
            p,
            f_m_e: f_m_i * self.tip,
        }
    }

    /// The base, the child link frame of every actuated joint and the tip,
    /// in the base frame (for drawing the arm); returns how many.
    pub fn link_frames(
        &self,
        q: &[f64; MAX_DOF],
        out: &mut [Isometry3<f64>; crate::MAX_LINK_FRAMES],
    ) -> usize {
        let mut f_m_i = Isometry3::identity();
        out[0] = f_m_i;
        for (i, (joint, qi)) in self.joints[..self.dof].iter().zip(q).enumerate() {
            f_m_i = f_m_i * joint.origin * joint.motion(*qi);
            out[i + 1] = f_m_i;
        }
        out[self.dof + 1] = f_m_i * self.tip;
        self.dof + 2
    }

    /// fJe: column i is [zᵢ × (p_e − pᵢ); zᵢ] for a revolute joint and
    /// [zᵢ; 0] for a prismatic one, all in the base frame.
    pub fn f_j_e(&self, frames: &Frames) -> Jacobian {
        let p_e = frames.f_m_e.translation.vector;
        let mut f_j_e = Jacobian::zeros();
        for i in 0..self.dof {
            let z = frames.z[i];
            let (v, w) = match self.joints[i].kind {
                JointKind::Revolute => (z.cross(&(p_e - frames.p[i])), z),
                JointKind::Prismatic => (z, Vector3::zeros()),
            };
            f_j_e.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            f_j_e.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        f_j_e
    }

    /// eJe = [fReᵀ 0; 0 fReᵀ] fJe.
    pub fn e_j_e(&self, frames: &Frames) -> Jacobian {
        let f_r_e = frames.f_m_e.rotation.to_rotation_matrix().into_inner();
        e_j_e_from_f_j_e(&f_r_e, &self.f_j_e(frames))
    }
}
