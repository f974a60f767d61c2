//! From a parsed URDF tree to the serial chain between two links: checks
//! the tree, walks from the tip up to the base, validates every joint on the
//! way and folds the fixed ones into their neighbours.

use std::collections::{HashMap, HashSet};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use urdf_rs::{Joint, JointType};

use super::chain::{Chain, ChainJoint};
use super::error::UrdfError;
use crate::robot::JointKind;
use crate::MAX_DOF;
use std::f64::consts::PI;

/// Position limit (±, rad) given to continuous joints: two turns of range.
pub const CONTINUOUS_LIMIT_RAD: f64 = 2.0 * PI;

/// At most this many names are listed in an error message.
const LISTED_NAMES: usize = 40;

/// The chain with everything the robot reports about its joints.
pub(super) struct Parsed {
    pub chain: Chain,
    pub joint_names: Vec<String>,
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
    /// Links rigidly attached to the tip, with their pose in the tip frame.
    pub rigid_on_tip: Vec<(String, Isometry3<f64>)>,
}

/// The tree of a URDF: each link's parent joint and each link's child joints.
struct Tree<'a> {
    joints: &'a [Joint],
    parent_joint: HashMap<&'a str, usize>,
    child_joints: HashMap<&'a str, Vec<usize>>,
}

impl<'a> Tree<'a> {
    /// Checks that every joint names defined links, that no link has two
    /// parents and that there is no loop.
    fn new(robot: &'a urdf_rs::Robot) -> Result<Self, UrdfError> {
        let links: HashSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        let mut parent_joint = HashMap::new();
        let mut child_joints: HashMap<&str, Vec<usize>> = HashMap::new();
        for (j, joint) in robot.joints.iter().enumerate() {
            for (role, link) in [("parent", &joint.parent.link), ("child", &joint.child.link)] {
                if !links.contains(link.as_str()) {
                    return Err(UrdfError::UndefinedLink {
                        joint: joint.name.clone(),
                        role,
                        link: link.clone(),
                    });
                }
            }
            if let Some(first) = parent_joint.insert(joint.child.link.as_str(), j) {
                return Err(UrdfError::ClosedChain {
                    link: joint.child.link.clone(),
                    first: robot.joints[first].name.clone(),
                    second: joint.name.clone(),
                });
            }
            child_joints
                .entry(joint.parent.link.as_str())
                .or_default()
                .push(j);
        }
        let tree = Self {
            joints: &robot.joints,
            parent_joint,
            child_joints,
        };
        for link in &robot.links {
            tree.ancestors(&link.name)?;
        }
        Ok(tree)
    }

    /// The links above `link`, nearest first; a loop if the walk comes back.
    fn ancestors(&self, link: &'a str) -> Result<Vec<&'a str>, UrdfError> {
        let mut above = Vec::new();
        let mut current = link;
        while let Some(&j) = self.parent_joint.get(current) {
            current = self.joints[j].parent.link.as_str();
            // Each link has one parent, so a walk longer than the number of
            // joints has met a link twice.
            if current == link || above.len() > self.joints.len() {
                return Err(UrdfError::Loop {
                    link: link.to_owned(),
                });
            }
            above.push(current);
        }
        Ok(above)
    }

    /// The joints from `base` down to `tip`, base first.
    fn path(&self, base: &'a str, tip: &'a str) -> Result<Vec<&'a Joint>, UrdfError> {
        let mut path = Vec::new();
        let mut current = tip;
        while current != base {
            let Some(&j) = self.parent_joint.get(current) else {
                let swapped = self.ancestors(base)?.contains(&tip);
                return Err(UrdfError::NotConnected {
                    base: base.to_owned(),
                    tip: tip.to_owned(),
                    ancestors: listed(self.ancestors(tip)?.into_iter()),
                    hint: if swapped {
                        " (the base is below the tip: swap --base and --tip)"
                    } else {
                        ""
                    },
                });
            };
            path.push(&self.joints[j]);
            current = self.joints[j].parent.link.as_str();
        }
        path.reverse();
        Ok(path)
    }

    /// Links below `tip` through fixed joints only, with their pose in the
    /// tip frame (the tip itself first, at the identity).
    fn rigid_below(&self, tip: &str) -> Result<Vec<(String, Isometry3<f64>)>, UrdfError> {
        let mut found = vec![(tip.to_owned(), Isometry3::identity())];
        let mut next = 0;
        while next < found.len() {
            let (link, t_m_link) = found[next].clone();
            next += 1;
            for &j in self.child_joints.get(link.as_str()).into_iter().flatten() {
                let joint = &self.joints[j];
                if joint.joint_type == JointType::Fixed {
                    found.push((joint.child.link.clone(), t_m_link * origin(joint)?));
                }
            }
        }
        Ok(found)
    }
}

/// The chain from `base` to `tip` of a parsed URDF.
pub(super) fn chain(robot: &urdf_rs::Robot, base: &str, tip: &str) -> Result<Parsed, UrdfError> {
    for (role, link) in [("base", base), ("tip", tip)] {
        if !robot.links.iter().any(|l| l.name == link) {
            return Err(UrdfError::UnknownLink {
                role,
                link: link.to_owned(),
                available: listed(robot.links.iter().map(|l| l.name.as_str())),
            });
        }
    }
    let tree = Tree::new(robot)?;
    let path = tree.path(base, tip)?;
    let actuated: Vec<&Joint> = path
        .iter()
        .copied()
        .filter(|j| j.joint_type != JointType::Fixed)
        .collect();
    if actuated.is_empty() {
        return Err(UrdfError::NoJoint {
            base: base.to_owned(),
            tip: tip.to_owned(),
        });
    }
    if actuated.len() > MAX_DOF {
        return Err(UrdfError::TooManyJoints {
            base: base.to_owned(),
            tip: tip.to_owned(),
            count: actuated.len(),
            joints: listed(actuated.iter().map(|j| j.name.as_str())),
        });
    }

    let mut parsed = Parsed {
        chain: Chain::new(Isometry3::identity()),
        joint_names: Vec::new(),
        q_min: [0.0; MAX_DOF],
        q_max: [0.0; MAX_DOF],
        dq_max: [0.0; MAX_DOF],
        rigid_on_tip: tree.rigid_below(tip)?,
    };
    // Fixed joints met since the last actuated joint, folded together.
    let mut pending = Isometry3::identity();
    for joint in path {
        let o = origin(joint)?;
        let Some(kind) = kind(joint)? else {
            pending *= o;
            continue;
        };
        let i = parsed.chain.dof;
        parsed.chain.joints[i] = ChainJoint {
            origin: pending * o,
            axis: axis(joint)?,
            kind,
        };
        (parsed.q_min[i], parsed.q_max[i], parsed.dq_max[i]) = limits(joint)?;
        parsed.joint_names.push(joint.name.clone());
        parsed.chain.dof += 1;
        pending = Isometry3::identity();
    }
    parsed.chain.tip = pending;
    Ok(parsed)
}

/// A URDF that urdf-rs refuses. urdf-rs says what is wrong, not where:
/// each top-level `<joint>` and `<link>` is parsed alone to name the first
/// one at fault.
pub(super) fn parse_error(xml: &str, err: &urdf_rs::UrdfError) -> UrdfError {
    UrdfError::Parse {
        place: culprit(xml).unwrap_or_default(),
        message: err.to_string(),
    }
}

/// " in joint `name`" (or link) of the first element that fails alone.
fn culprit(xml: &str) -> Option<String> {
    let root: ::xml::Element = xml.parse().ok()?;
    // Limits and origins are read by version (URDF 1.2 changed them).
    let version = root
        .get_attribute("version", None)
        .map(|v| format!(" version=\"{}\"", ::xml::escape(v)))
        .unwrap_or_default();
    root.children.iter().find_map(|child| {
        let ::xml::Xml::ElementNode(element) = child else {
            return None;
        };
        if element.name != "joint" && element.name != "link" {
            return None;
        }
        let alone = format!("<robot name=\"probe\"{version}>{element}</robot>");
        urdf_rs::read_from_string(&alone).err().map(|_| {
            let name = element.get_attribute("name", None).unwrap_or("(unnamed)");
            format!(" in {} `{name}`", element.name)
        })
    })
}

/// The kind of an actuated joint (`None` for a fixed one), refusing mimic
/// joints and the types a chain cannot hold.
fn kind(joint: &Joint) -> Result<Option<JointKind>, UrdfError> {
    if joint.joint_type == JointType::Fixed {
        return Ok(None);
    }
    if let Some(mimic) = &joint.mimic {
        return Err(UrdfError::Mimic {
            joint: joint.name.clone(),
            leader: mimic.joint.clone(),
        });
    }
    let unsupported = |kind| UrdfError::UnsupportedJoint {
        joint: joint.name.clone(),
        kind,
    };
    match joint.joint_type {
        JointType::Revolute | JointType::Continuous => Ok(Some(JointKind::Revolute)),
        JointType::Prismatic => Ok(Some(JointKind::Prismatic)),
        JointType::Fixed => Ok(None),
        JointType::Floating => Err(unsupported("floating")),
        JointType::Planar => Err(unsupported("planar")),
        JointType::Spherical => Err(unsupported("spherical")),
    }
}

/// The joint's `<origin>` as a pose (URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)).
fn origin(joint: &Joint) -> Result<Isometry3<f64>, UrdfError> {
    let xyz = finite(joint, "origin xyz", *joint.origin.xyz)?;
    let [roll, pitch, yaw] = finite(joint, "origin rpy", *joint.origin.rpy)?;
    Ok(Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    ))
}

/// The joint's `<axis>`, normalised as urdfdom and Pinocchio do.
fn axis(joint: &Joint) -> Result<nalgebra::Unit<Vector3<f64>>, UrdfError> {
    let v = Vector3::from(finite(joint, "axis xyz", *joint.axis.xyz)?);
    nalgebra::Unit::try_new(v, 1e-12).ok_or_else(|| UrdfError::ZeroAxis {
        joint: joint.name.clone(),
    })
}

/// (q_min, q_max, dq_max) of an actuated joint. A continuous joint gets
/// ±`CONTINUOUS_LIMIT_RAD`, whatever its `<limit>` says about position.
fn limits(joint: &Joint) -> Result<(f64, f64, f64), UrdfError> {
    let limit = &joint.limit;
    let problem = |problem: String| UrdfError::Limits {
        joint: joint.name.clone(),
        problem,
    };
    for (field, value) in [
        ("limit lower", limit.lower),
        ("limit upper", limit.upper),
        ("limit velocity", limit.velocity),
    ] {
        if value.is_nan() {
            return Err(UrdfError::NonFinite {
                joint: joint.name.clone(),
                field,
                value: value.to_string(),
            });
        }
    }
    let dq_max = limit.velocity;
    if dq_max == f64::INFINITY {
        return Err(problem(
            "no velocity limit (velocity omitted in a URDF 1.2 <limit>)".into(),
        ));
    }
    if dq_max <= 0.0 {
        return Err(problem(format!(
            "velocity limit {dq_max} (no <limit> element, or velocity ≤ 0)"
        )));
    }
    if joint.joint_type == JointType::Continuous {
        return Ok((-CONTINUOUS_LIMIT_RAD, CONTINUOUS_LIMIT_RAD, dq_max));
    }
    let (lower, upper) = (limit.lower, limit.upper);
    if !lower.is_finite() || !upper.is_finite() {
        return Err(problem(format!(
            "unbounded position limits [{lower}, {upper}] (omitted in a URDF 1.2 <limit>; an endless revolute joint is type=\"continuous\")"
        )));
    }
    if lower >= upper {
        return Err(problem(format!(
            "position limits [{lower}, {upper}] leave no range (no <limit> element, or lower ≥ upper)"
        )));
    }
    Ok((lower, upper, dq_max))
}

/// The three numbers of an `<origin>` or `<axis>` attribute, all finite.
fn finite(joint: &Joint, field: &'static str, v: [f64; 3]) -> Result<[f64; 3], UrdfError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(UrdfError::NonFinite {
            joint: joint.name.clone(),
            field,
            value: format!("{} {} {}", v[0], v[1], v[2]),
        })
    }
}

/// Names for an error message, comma-separated, at most `LISTED_NAMES`.
fn listed<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let names: Vec<&str> = names.collect();
    let mut text = names[..names.len().min(LISTED_NAMES)].join(", ");
    if names.len() > LISTED_NAMES {
        text.push_str(&format!(", … ({} in all)", names.len()));
    }
    if text.is_empty() {
        text.push_str("(none)");
    }
    text
}
