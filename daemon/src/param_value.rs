//! `ParamValue`: a scheme parameter's value as a configuration file or a
//! recording's header gives it, below both and below the controller that
//! applies it.

use serde::Deserialize;

/// A scheme parameter's value in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ParamValue {
    Number(f64),
    Choice(String),
}
