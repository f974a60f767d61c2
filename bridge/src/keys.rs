//! Zenoh key expressions of a namespace: `servod/<ns>/telemetry`,
//! `servod/<ns>/status`, `servod/<ns>/control`. Namespaces are checked by
//! `shm_types::ServiceNames::new` ([A-Za-z0-9_-], 1 to 64 characters), so
//! they never contain key-expression syntax (`*`, `$`, `/`).

/// First chunk of every key expression of the bridge.
pub const ROOT: &str = "servod";

/// The key expressions of one namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    /// Decimated telemetry, one `servoctl watch --json` record per sample.
    pub telemetry: String,
    /// Queryable: `servoctl status --json` plus the bridge's counters.
    pub status: String,
    /// Queryable: control requests as JSON (`servod_schemas::wire::RequestJson`).
    pub control: String,
}

impl Keys {
    /// The keys of `namespace`, which must be a valid servod namespace.
    pub fn new(namespace: &str) -> Result<Self, shm_types::services::InvalidNamespace> {
        shm_types::ServiceNames::new(namespace)?;
        let k = |leaf: &str| format!("{ROOT}/{namespace}/{leaf}");
        Ok(Self {
            telemetry: k("telemetry"),
            status: k("status"),
            control: k("control"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_nest_the_namespace_under_servod() {
        let k = Keys::new("rig-2").expect("valid namespace");
        assert_eq!(k.telemetry, "servod/rig-2/telemetry", "telemetry key");
        assert_eq!(k.status, "servod/rig-2/status", "status key");
        assert_eq!(k.control, "servod/rig-2/control", "control key");
    }

    #[test]
    fn namespaces_with_key_expression_syntax_are_rejected() {
        for bad in ["a/b", "**", "x$*", ""] {
            assert!(Keys::new(bad).is_err(), "{bad:?} must be rejected");
        }
    }
}
