//! Service names: every process builds them here, so no binary spells a topic.

/// Default namespace of a rig.
pub const DEFAULT_NAMESPACE: &str = "servod";

/// The service names of one namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    pub joint_state: String,
    pub sensor: String,
    pub joint_velocity: String,
    pub telemetry: String,
    pub control: String,
    /// Request-response service of the plant (state changes, fault injection).
    pub plant_control: String,
    /// Event service the plant notifies after publishing samples.
    pub sample_event: String,
    /// Event service the daemon notifies after publishing a command.
    pub command_event: String,
    /// Camera frames (`ImageFrame`), from a plant or a camera driver to `servod-vision`.
    pub image: String,
}

/// Why a namespace cannot name services.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InvalidNamespace(pub String);

impl core::fmt::Display for InvalidNamespace {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "invalid namespace {:?}: use 1 to 64 characters from [A-Za-z0-9_-]",
            self.0
        )
    }
}

impl std::error::Error for InvalidNamespace {}

impl ServiceNames {
    pub fn new(namespace: &str) -> Result<Self, InvalidNamespace> {
        let ok = !namespace.is_empty()
            && namespace.len() <= 64
            && namespace
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !ok {
            return Err(InvalidNamespace(namespace.to_string()));
        }
        let n = |s: &str| format!("{namespace}/{s}");
        Ok(Self {
            joint_state: n("joint_state"),
            sensor: n("sensor"),
            joint_velocity: n("joint_velocity"),
            telemetry: n("telemetry"),
            control: n("control"),
            plant_control: n("plant_control"),
            sample_event: n("sample_event"),
            command_event: n("command_event"),
            image: n("image"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn namespaces_with_separators_are_rejected() {
        assert!(ServiceNames::new("rig-1").is_ok(), "plain names are fine");
        assert!(
            ServiceNames::new("a/b").is_err(),
            "a slash would nest services"
        );
        assert!(ServiceNames::new("").is_err(), "empty namespace");
    }
}

/// Quality-of-service settings every process uses when it opens or creates
/// a service, so that `open_or_create` succeeds whichever process comes first.
pub mod qos {
    /// Samples a late subscriber gets on connection (the latest state).
    pub const HISTORY: usize = 1;
    /// Queue depth per subscriber for the 1 kHz streams (the newest wins).
    pub const STREAM_BUFFER: usize = 4;
    /// Queue depth per telemetry subscriber (watchers may lag a little).
    pub const TELEMETRY_BUFFER: usize = 16;
    pub const MAX_PUBLISHERS: usize = 2;
    pub const MAX_SUBSCRIBERS: usize = 16;
    pub const MAX_NODES: usize = 32;
    pub const MAX_CLIENTS: usize = 16;
    pub const MAX_SERVERS: usize = 2;
    /// Event services (`sample_event`, `command_event`): notifiers, listeners.
    pub const EVENT_MAX_NOTIFIERS: usize = 16;
    pub const EVENT_MAX_LISTENERS: usize = 16;
    /// `image`: every sample has the payload's maximum size (2.76 MB), so
    /// the pool is kept small: the newest frame for a late subscriber, two
    /// queued per subscriber, up to eight subscribers (vision, bridge,
    /// recorder, tests).
    pub const IMAGE_HISTORY: usize = 1;
    pub const IMAGE_BUFFER: usize = 2;
    pub const IMAGE_MAX_SUBSCRIBERS: usize = 8;
}
