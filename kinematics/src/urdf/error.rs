//! Why a URDF cannot become a servod robot: each variant names the link or
//! joint at fault and says how to fix the file or the flags.

use std::path::PathBuf;

use crate::MAX_DOF;

/// A URDF that cannot be loaded as a serial chain from `base` to `tip`.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file cannot be read.
    #[error("cannot read the URDF file {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Not XML, or not a `<robot>` the URDF parser understands (a missing
    /// attribute, a vector without three numbers, …). `place` names the
    /// first `<joint>` or `<link>` at fault when one can be found.
    #[error("the URDF does not parse{place}: {message} (check that it is plain URDF, not xacro, and well-formed XML)")]
    Parse { place: String, message: String },
    /// `--base` or `--tip` names a link the file does not have.
    #[error("the {role} link `{link}` is not in the URDF; its links are: {available}")]
    UnknownLink {
        role: &'static str,
        link: String,
        available: String,
    },
    /// A joint refers to a link the file does not define.
    #[error("joint `{joint}` has {role} link `{link}`, which the URDF does not define: add <link name=\"{link}\"/> or fix the joint's <{role} link=\"…\"/>")]
    UndefinedLink {
        joint: String,
        role: &'static str,
        link: String,
    },
    /// A link is the child of two joints: the joints close a loop, and URDF
    /// describes trees only.
    #[error("link `{link}` is the child of two joints, `{first}` and `{second}`: a closed chain, which URDF cannot describe; keep one of the two joints")]
    ClosedChain {
        link: String,
        first: String,
        second: String,
    },
    /// Following parent joints from a link comes back to it.
    #[error("the joints form a loop through link `{link}` (a link is its own ancestor); URDF describes trees only")]
    Loop { link: String },
    /// The tip is not below the base in the tree.
    #[error("tip link `{tip}` is not below base link `{base}` in the URDF tree; the links above `{tip}` are: {ancestors}{hint}")]
    NotConnected {
        base: String,
        tip: String,
        ancestors: String,
        /// Extra advice, e.g. that base and tip are swapped.
        hint: &'static str,
    },
    /// `base` and `tip` are the same link, or only fixed joints join them.
    #[error(
        "no actuated joint between `{base}` and `{tip}`: pick a tip link further from the base"
    )]
    NoJoint { base: String, tip: String },
    /// More actuated joints than servod supports.
    #[error("{count} actuated joints between `{base}` and `{tip}` ({joints}); servod supports at most {MAX_DOF}: pick a tip or base link that spans fewer joints")]
    TooManyJoints {
        base: String,
        tip: String,
        count: usize,
        joints: String,
    },
    /// A joint on the chain whose type servod cannot servo.
    #[error("joint `{joint}` is `{kind}`: a serial chain may hold revolute, continuous, prismatic and fixed joints only")]
    UnsupportedJoint { joint: String, kind: &'static str },
    /// A mimic joint on the chain (it is not independently actuated).
    #[error("joint `{joint}` mimics `{leader}`: mimic joints are not supported on the chain; make it a fixed joint or move the tip link before it")]
    Mimic { joint: String, leader: String },
    /// A joint's limits are missing or unusable.
    #[error("joint `{joint}`: {problem}; servod needs <limit lower=\"…\" upper=\"…\" velocity=\"…\" effort=\"…\"/> with lower < upper and velocity > 0, all finite (a continuous joint needs velocity only)")]
    Limits { joint: String, problem: String },
    /// A number in a joint on the chain is NaN or infinite.
    #[error("joint `{joint}`: {field} is not finite ({value})")]
    NonFinite {
        joint: String,
        field: &'static str,
        value: String,
    },
    /// A zero joint axis has no direction.
    #[error("joint `{joint}`: its axis is zero; give <axis xyz=\"…\"/> a non-zero direction")]
    ZeroAxis { joint: String },
    /// `e_m_link` was asked for a link that is not rigidly attached to the tip.
    #[error("link `{link}` is not rigidly attached to the tip link `{tip}` (it must hang below the tip through fixed joints only); such links are: {available}")]
    NotOnTip {
        link: String,
        tip: String,
        available: String,
    },
}
