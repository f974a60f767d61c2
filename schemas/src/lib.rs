//! The JSON forms of what leaves a servod machine, and their JSON Schemas:
//! one schema per topic, shared by the client (`servoctl --json`, remote
//! control), the bridge (Zenoh, the Foxglove live view) and the daemon's
//! recorder (MCAP), so a recording and the live view carry the same topics
//! and one Foxglove layout opens both.
//!
//! - `wire`: control requests, responses and helper lines on the network;
//! - `telemetry`: the `servoctl watch --json` record (`/servod/telemetry`);
//! - `status`: `servoctl status --json` (and the bridge's status reply);
//! - `names`: names of fault and real-time option bits;
//! - `topics`: the per-quantity and decoded-input topics;
//! - `scene`: `foxglove.*` messages for the 3D and Image panels;
//! - `schema`: builders of the JSON Schemas; `rules`: the Foxglove /
//!   Lichtblick parser's rules as a check;
//! - `fixture` (feature `fixtures`): samples for tests of the JSON forms.
//!
//! Layering: above `shm_types` (payloads) and `kinematics` (link frames),
//! below `client`, `bridge` and `daemon`.

#[cfg(any(test, feature = "fixtures"))]
pub mod fixture;
pub mod names;
pub mod rules;
pub mod scene;
pub mod schema;
pub mod status;
pub mod telemetry;
pub mod topics;
pub mod wire;

pub use topics::TopicSpec;

/// Every viewer-readable topic with its schema: [`topics::specs`] then
/// [`scene::specs`].
pub fn all_specs() -> Vec<TopicSpec> {
    let mut v = topics::specs();
    v.extend(scene::specs());
    v
}

#[cfg(test)]
mod tests;
