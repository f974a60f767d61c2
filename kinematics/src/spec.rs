//! Which robot a configuration names: a built-in model (`viper850`,
//! `gantry6`, `cartesian2d`) or a URDF file (`urdf:FILE`, with the base and
//! tip links given beside it, as `--base` and `--tip`).

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::robot::{by_name, Robot, ROBOT_NAMES};
use crate::urdf::{UrdfError, UrdfRobot};

/// Prefix of a URDF robot spec.
pub const URDF_PREFIX: &str = "urdf:";

/// A robot as a configuration names it. Parse with `str::parse`; the text
/// form (`Display`) parses back to the same spec.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotSpec {
    /// One of `ROBOT_NAMES`.
    Builtin(&'static str),
    /// A URDF file (a relative path is taken from the working directory;
    /// in a configuration file, from the file's directory: `relative_to_file`).
    Urdf(PathBuf),
}

/// A robot spec that does not parse or does not load.
#[derive(Debug, thiserror::Error)]
pub enum RobotSpecError {
    #[error("unknown robot `{0}`: use one of {names} or urdf:FILE", names = ROBOT_NAMES.join(", "))]
    UnknownName(String),
    #[error("robot `urdf:` names no file: write urdf:PATH/TO/ROBOT.urdf")]
    EmptyPath,
    #[error("robot `{spec}` needs its {role} link: give --{role} LINK (or the `{role}` key)")]
    MissingLink { spec: String, role: &'static str },
    #[error("robot `{name}` is built in: --base and --tip apply to urdf:FILE robots only")]
    LinksForBuiltin { name: &'static str },
    #[error("robot `{spec}`: {source}")]
    Urdf {
        spec: String,
        #[source]
        source: UrdfError,
    },
}

impl FromStr for RobotSpec {
    type Err = RobotSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Some(path) = s.strip_prefix(URDF_PREFIX) {
            return if path.is_empty() {
                Err(RobotSpecError::EmptyPath)
            } else {
                Ok(Self::Urdf(PathBuf::from(path)))
            };
        }
        ROBOT_NAMES
            .iter()
            .find(|name| **name == s)
            .map(|name| Self::Builtin(name))
            .ok_or_else(|| RobotSpecError::UnknownName(s.to_owned()))
    }
}

impl fmt::Display for RobotSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Builtin(name) => f.write_str(name),
            Self::Urdf(path) => write!(f, "{URDF_PREFIX}{}", path.display()),
        }
    }
}

impl RobotSpec {
    /// The model, with its default (built-in) or file (URDF) limits. A URDF
    /// robot needs both links; a built-in one takes neither. Allocates and
    /// reads the file: call at start-up.
    pub fn load(
        &self,
        base: Option<&str>,
        tip: Option<&str>,
    ) -> Result<Box<dyn Robot>, RobotSpecError> {
        match self {
            Self::Builtin(name) => {
                if base.is_some() || tip.is_some() {
                    return Err(RobotSpecError::LinksForBuiltin { name });
                }
                by_name(name).ok_or_else(|| RobotSpecError::UnknownName((*name).to_owned()))
            }
            Self::Urdf(path) => {
                let spec = self.to_string();
                let link = |link: Option<&str>, role| {
                    link.map(str::to_owned)
                        .ok_or_else(|| RobotSpecError::MissingLink {
                            spec: spec.clone(),
                            role,
                        })
                };
                let (base, tip) = (link(base, "base")?, link(tip, "tip")?);
                let robot = UrdfRobot::from_file(path, &base, &tip)
                    .map_err(|source| RobotSpecError::Urdf { spec, source })?;
                Ok(Box::new(robot))
            }
        }
    }
}

/// A robot spec read from a configuration file in `dir`: a relative
/// `urdf:` path is taken from that directory (as a file names its
/// neighbours), so the file works from any working directory. Built-in
/// names and absolute paths are returned unchanged.
pub fn relative_to_file(spec: &str, dir: &Path) -> String {
    match spec.strip_prefix(URDF_PREFIX) {
        Some(path) if !path.is_empty() && Path::new(path).is_relative() => {
            format!("{URDF_PREFIX}{}", dir.join(path).display())
        }
        _ => spec.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_relative_urdf_path_in_a_file_is_taken_from_the_files_directory() {
        let dir = Path::new("/etc/servod");
        assert_eq!(
            relative_to_file("urdf:arm.urdf", dir),
            "urdf:/etc/servod/arm.urdf"
        );
        assert_eq!(
            relative_to_file("urdf:/opt/arm.urdf", dir),
            "urdf:/opt/arm.urdf",
            "absolute paths stay"
        );
        assert_eq!(
            relative_to_file("viper850", dir),
            "viper850",
            "built-in names stay"
        );
        assert_eq!(
            relative_to_file("urdf:", dir),
            "urdf:",
            "an empty path stays an error"
        );
    }
}
