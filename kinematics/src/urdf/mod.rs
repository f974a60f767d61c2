//! A serial arm read from its URDF: the chain of joints from a base link to
//! a tip link, as ros2_control, MoveIt and Pinocchio read it.
//!
//! - `parse`: from the URDF tree (read by the `urdf-rs` crate) to the chain
//!   between two links, with every check that makes a bad file a clear
//!   error at start-up.
//! - `chain`: the precomputed chain and its allocation-free evaluation.
//! - `error`: `UrdfError`, one variant per way a file or the links can be wrong.
//!
//! What is read:
//! - revolute, continuous and prismatic joints are actuated, in chain
//!   order from the base; fixed joints fold into the next actuated joint's
//!   origin (or into the tip). Floating, planar and spherical joints on the
//!   chain, and mimic joints on the chain, are refused. Joints off the chain
//!   (a gripper's fingers, say) are only checked for a consistent tree.
//! - `<origin xyz rpy>` (R = Rz(yaw) Ry(pitch) Rx(roll), URDF's convention)
//!   and `<axis xyz>` (normalised; default x, as URDF says).
//! - `<limit lower upper velocity>`: the hard position limits and the
//!   maximum speed. A revolute or prismatic joint needs all three (finite,
//!   lower < upper, velocity > 0). A continuous joint needs a velocity; its
//!   position limits are ±`CONTINUOUS_LIMIT_RAD` (two turns of range, as
//!   the Viper's joint 6 and a UR arm's software limits), so that the laws'
//!   joint-limit costs stay finite and the plant keeps cables from winding
//!   up without bound. `<safety_controller>` soft limits are not used.
//!
//! The end-effector frame e is the tip link's frame; the base frame f is
//! the base link's frame. fJe is the (v, ω) of e's origin in f, eJe the same
//! twist in e (`Robot`'s convention).

mod chain;
mod error;
mod parse;

use std::path::Path;

use nalgebra::Isometry3;

use crate::robot::{Jacobian, JointKind, Robot};
use crate::MAX_DOF;
use chain::Chain;
pub use error::UrdfError;
pub use parse::CONTINUOUS_LIMIT_RAD;

/// A serial chain read from a URDF, from a base link to a tip link.
///
/// The limits are public, as for the built-in models, so that a
/// configuration can narrow them; they start as the file's.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfRobot {
    /// `<robot name>` of the file.
    robot_name: String,
    base: String,
    tip: String,
    joint_names: Vec<String>,
    chain: Chain,
    rigid_on_tip: Vec<(String, Isometry3<f64>)>,
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
}

impl UrdfRobot {
    /// Reads the chain from `base_link` to `tip_link` of a URDF file.
    /// Allocates: call at start-up.
    pub fn from_file(
        path: impl AsRef<Path>,
        base_link: &str,
        tip_link: &str,
    ) -> Result<Self, UrdfError> {
        let path = path.as_ref();
        let xml = std::fs::read_to_string(path).map_err(|source| UrdfError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_str(&xml, base_link, tip_link)
    }

    /// Reads the chain from `base_link` to `tip_link` of a URDF document.
    #[allow(clippy::should_implement_trait)] // two links besides the text
    pub fn from_str(xml: &str, base_link: &str, tip_link: &str) -> Result<Self, UrdfError> {
        let robot = urdf_rs::read_from_string(xml).map_err(|e| parse::parse_error(xml, &e))?;
        let parsed = parse::chain(&robot, base_link, tip_link)?;
        Ok(Self {
            robot_name: robot.name,
            base: base_link.to_owned(),
            tip: tip_link.to_owned(),
            joint_names: parsed.joint_names,
            chain: parsed.chain,
            rigid_on_tip: parsed.rigid_on_tip,
            q_min: parsed.q_min,
            q_max: parsed.q_max,
            dq_max: parsed.dq_max,
        })
    }

    /// `<robot name>` of the file.
    pub fn robot_name(&self) -> &str {
        &self.robot_name
    }

    /// The base link (frame f).
    pub fn base_link(&self) -> &str {
        &self.base
    }

    /// The tip link (frame e).
    pub fn tip_link(&self) -> &str {
        &self.tip
    }

    /// Names of the actuated joints, base first (the order of q).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Pose of a link rigidly attached to the tip (through fixed joints
    /// only) in the tip frame: eM(link). A camera link in the URDF gives
    /// eMc this way. The tip itself gives the identity.
    pub fn e_m_link(&self, link: &str) -> Result<Isometry3<f64>, UrdfError> {
        self.rigid_on_tip
            .iter()
            .find(|(name, _)| name == link)
            .map(|(_, e_m_link)| *e_m_link)
            .ok_or_else(|| UrdfError::NotOnTip {
                link: link.to_owned(),
                tip: self.tip.clone(),
                available: self
                    .rigid_on_tip
                    .iter()
                    .map(|(name, _)| name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

impl Robot for UrdfRobot {
    /// "urdf", as configurations spell the model (`urdf:FILE`); the file's
    /// own name is `robot_name`.
    fn name(&self) -> &'static str {
        "urdf"
    }
    fn dof(&self) -> usize {
        self.chain.dof
    }
    fn joint_kind(&self, i: usize) -> JointKind {
        self.chain.joints[i.min(MAX_DOF - 1)].kind
    }
    crate::limits_from_fields!();
    /// Pose of the tip link in the base link. Allocation-free.
    fn f_m_e(&self, q: &[f64; MAX_DOF]) -> Isometry3<f64> {
        self.chain.frames(q).f_m_e
    }
    /// (v, ω) of the tip origin in the base frame. Allocation-free.
    fn f_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        self.chain.f_j_e(&self.chain.frames(q))
    }
    /// (v, ω) of the tip origin in the tip frame. Allocation-free.
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        self.chain.e_j_e(&self.chain.frames(q))
    }
    /// The base, each actuated joint's child link, the tip. Allocation-free.
    fn link_frames(
        &self,
        q: &[f64; MAX_DOF],
        out: &mut [Isometry3<f64>; crate::MAX_LINK_FRAMES],
    ) -> usize {
        self.chain.link_frames(q, out)
    }
}
