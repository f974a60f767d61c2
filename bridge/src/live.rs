//! Foxglove live view: a Foxglove WebSocket server (`foxglove` crate) with
//! one JSON channel per topic of `servod_schemas` (the same topics and
//! schemas `servod --record` writes, so `foxglove-layout.json` opens both),
//! plus `/servod/bridge`, the bridge's own lag and drops.
//!
//! Plots: `/servod/telemetry`, `/servod/error`, `/servod/image_points`,
//! `/servod/joints`, `/servod/weights`, `/servod/lambda`, `/servod/latency`;
//! decoded inputs: `/servod/joint_state`, `/servod/sensor`; 3D and Image
//! panels: `/servod/tf`, `/servod/scene`, `/servod/camera/calibration`,
//! `/servod/camera/annotations` (`foxglove.*` schemas), and the frames on
//! `/servod/camera/image` (`foxglove.RawImage`, protobuf: `camera`). Messages are only
//! serialized for channels that have a subscriber; the log time is wall
//! clock, the payload keeps the loop's monotonic `stamp_ns`.
//!
//! The 3D view draws the arm servod runs and its camera at servod's eMc,
//! both read from servod's configuration and flags (`arm`); a recording
//! draws the same from servod itself.

use crate::arm::{ArmWatch, ViewModel};
use crate::feed::{CountersSnapshot, Sample};
use anyhow::{anyhow, Context, Result};
use foxglove::{ChannelBuilder, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use serde::Serialize;
use servod_schemas::schema::{self, stamped};
use servod_schemas::topics::{self, topic, JointStateJson, SensorJson};
use servod_schemas::{all_specs, scene, TopicSpec};
use std::sync::Arc;

/// `/servod/bridge`: how far behind the loop the bridge is.
pub const BRIDGE_TOPIC: &str = "/servod/bridge";

/// `/servod/bridge`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BridgeLag {
    pub tick: u64,
    pub stamp_ns: u64,
    /// From the loop's stamp to the bridge reading the sample, µs.
    pub age_us: f64,
    /// Telemetry samples the bridge never saw (it fell behind the loop).
    pub missed: u64,
    /// Samples the bridge dropped because its publisher was behind.
    pub dropped: u64,
}

impl BridgeLag {
    pub fn new(s: &Sample, counters: &CountersSnapshot) -> Self {
        let t = &s.telemetry;
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            age_us: s.received_ns.saturating_sub(t.stamp_ns) as f64 * 1e-3,
            missed: counters.missed,
            dropped: counters.handoff_dropped,
        }
    }
}

/// Every live channel: the shared topics (not `/servod/command`, which
/// only a recording holds), then `/servod/bridge`.
pub fn channel_specs() -> Vec<TopicSpec> {
    let mut specs: Vec<TopicSpec> = all_specs()
        .into_iter()
        .filter(|s| s.topic != topic::COMMAND)
        .collect();
    specs.push(TopicSpec {
        topic: BRIDGE_TOPIC,
        schema_name: "servod.BridgeLag",
        schema: schema::root(
            "servod.BridgeLag",
            "The bridge's lag behind the loop and its drops",
            &stamped(vec![
                (
                    "age_us",
                    schema::number("loop stamp to the bridge reading the sample, µs"),
                ),
                (
                    "missed",
                    schema::unsigned("telemetry samples the bridge never saw"),
                ),
                (
                    "dropped",
                    schema::unsigned("samples dropped because the publisher was behind"),
                ),
            ]),
            &[],
        ),
    });
    specs
}

/// Wall clock now, ns since the Unix epoch.
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

fn json<T: Serialize>(v: &T) -> Option<Vec<u8>> {
    serde_json::to_vec(v).ok()
}

/// The messages of one sample for the topics in `wanted`, as (topic, JSON).
pub fn messages(
    s: &Sample,
    counters: &CountersSnapshot,
    view: &ViewModel,
    wanted: &dyn Fn(&str) -> bool,
    wall_ns: u64,
) -> Vec<(&'static str, Vec<u8>)> {
    let t = &s.telemetry;
    let mut out: Vec<(&'static str, Vec<u8>)> = topics::telemetry_messages(t, s.limits.as_ref())
        .into_iter()
        .filter(|(topic, _)| wanted(topic))
        .collect();
    let mut push = |topic: &'static str, make: &dyn Fn() -> Option<Vec<u8>>| {
        if wanted(topic) {
            if let Some(bytes) = make() {
                out.push((topic, bytes));
            }
        }
    };
    push(topic::JOINT_STATE, &|| {
        s.joint.as_ref().and_then(|j| json(&JointStateJson::new(j)))
    });
    push(topic::SENSOR, &|| {
        s.sensor.as_ref().and_then(|x| json(&SensorJson::new(x)))
    });
    push(BRIDGE_TOPIC, &|| json(&BridgeLag::new(s, counters)));
    let scene_wanted = [
        scene::topic::TF,
        scene::topic::SCENE,
        scene::topic::CALIBRATION,
        scene::topic::ANNOTATIONS,
    ]
    .iter()
    .any(|t| wanted(t));
    if scene_wanted {
        let arm = view.robots.for_sample(s.joint.as_ref()).ok();
        for (topic, bytes) in scene::scene_messages(arm, &view.e_m_c, t, s.sensor.as_ref(), wall_ns)
        {
            if wanted(topic) {
                out.push((topic, bytes));
            }
        }
    }
    out
}

// ---------------------------------------------------------------- server

/// The running server and its channels (same order as `channel_specs`).
pub struct Live {
    _server: WebSocketServerHandle,
    /// `/servod/camera/image` (fed by `camera::spawn_image_feed`).
    pub image: Arc<foxglove::Channel<foxglove::messages::RawImage>>,
    /// The server and the channels only hold weak references to it.
    _context: Arc<foxglove::Context>,
    channels: Vec<Arc<RawChannel>>,
    view: Arc<ViewModel>,
    arm_watch: ArmWatch,
    pub port: u16,
}

/// Splits "host:port" ("[::1]:8765" for IPv6).
pub fn parse_addr(addr: &str) -> Result<(String, u16)> {
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| anyhow!("--foxglove {addr}: expected HOST:PORT, e.g. 127.0.0.1:8765"))?;
    let port: u16 = port
        .parse()
        .map_err(|_| anyhow!("--foxglove {addr}: {port:?} is not a port number"))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(anyhow!(
            "--foxglove {addr}: the host is missing, e.g. 127.0.0.1:{port}"
        ));
    }
    Ok((host.to_string(), port))
}

impl Live {
    /// Starts the server on `addr` ("host:port") for namespace `namespace`,
    /// drawing the arm of `view`.
    pub fn start(addr: &str, namespace: &str, view: Arc<ViewModel>) -> Result<Self> {
        let (host, port) = parse_addr(addr)?;
        let context = foxglove::Context::new();
        let mut channels = Vec::new();
        for spec in channel_specs() {
            let schema = Schema::new(
                spec.schema_name,
                "jsonschema",
                serde_json::to_vec(&spec.schema)?,
            );
            let channel = ChannelBuilder::new(spec.topic)
                .context(&context)
                .message_encoding("json")
                .schema(schema)
                .add_metadata("namespace", namespace)
                .build_raw()
                .map_err(|e| anyhow!("{e}"))
                .with_context(|| format!("cannot create the Foxglove channel {}", spec.topic))?;
            channels.push(channel);
        }
        let image = Arc::new(
            ChannelBuilder::new(crate::camera::IMAGE_TOPIC)
                .context(&context)
                .add_metadata("namespace", namespace)
                .build::<foxglove::messages::RawImage>(),
        );
        // The SDK's server on loopback, behind a front that also accepts
        // the specification's subprotocol name (see `subprotocol`).
        let server = WebSocketServer::new()
            .name(format!("servod-bridge ({namespace})"))
            .bind("127.0.0.1", 0)
            .context(&context)
            .start_blocking()
            .map_err(|e| anyhow!("{e}"))
            .with_context(|| format!("--foxglove {addr}: cannot start the WebSocket server"))?;
        let port = crate::subprotocol::front((&host, port), server.port())
            .with_context(|| format!("--foxglove {addr}: cannot start the WebSocket server"))?;
        Ok(Self {
            _server: server,
            image,
            _context: context,
            channels,
            view,
            arm_watch: ArmWatch::default(),
            port,
        })
    }

    /// Logs one sample on every channel that has a subscriber (and, once
    /// per change, why the arm is not drawn).
    pub fn log(&self, s: &Sample, counters: &CountersSnapshot) {
        let outcome = self.view.robots.for_sample(s.joint.as_ref()).map(|_| ());
        match self.arm_watch.observe(outcome) {
            Some((true, line)) => tracing::warn!("{line}"),
            Some((false, line)) => tracing::info!("{line}"),
            None => {}
        }
        let subscribed = |topic: &str| {
            self.channels
                .iter()
                .any(|c| c.topic() == topic && c.has_sinks())
        };
        for (topic, bytes) in messages(s, counters, &self.view, &subscribed, wall_ns()) {
            if let Some(c) = self.channels.iter().find(|c| c.topic() == topic) {
                c.log(&bytes);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;
    use servod_schemas::{fixture, rules};
    use std::collections::{BTreeMap, BTreeSet};

    fn sample() -> Sample {
        let joint = fixture::joint_state();
        Sample {
            telemetry: fixture::telemetry(),
            limits: Some(crate::feed::JointLimits::from_joint_state(&joint)),
            joint: Some(joint),
            sensor: Some(fixture::sensor()),
            received_ns: fixture::STAMP_NS + 250_000,
        }
    }

    #[test]
    fn every_live_channel_passes_the_foxglove_parser_rules_and_gets_messages() {
        let specs = channel_specs();
        for spec in &specs {
            rules::check(&spec.schema).unwrap_or_else(|e| panic!("{}: {e}", spec.topic));
        }
        let view = ViewModel::default();
        let msgs = messages(&sample(), &CountersSnapshot::default(), &view, &|_| true, 5);
        let by_topic: BTreeMap<&str, Value> = msgs
            .iter()
            .map(|(t, b)| (*t, serde_json::from_slice(b).expect("JSON")))
            .collect();
        let topics: BTreeSet<&str> = specs.iter().map(|s| s.topic).collect();
        assert_eq!(
            by_topic.keys().copied().collect::<BTreeSet<_>>(),
            topics,
            "one message per advertised channel"
        );
        for spec in &specs {
            let m = &by_topic[spec.topic];
            let props = spec.schema["properties"].as_object().expect("properties");
            for k in m.as_object().expect("object").keys() {
                assert!(
                    props.contains_key(k),
                    "{}: field {k} not in the schema",
                    spec.topic
                );
            }
        }
        assert_eq!(by_topic[BRIDGE_TOPIC]["age_us"], 250.0, "received − stamp");
        assert!(
            by_topic["/servod/error"].get("error_px").is_none(),
            "NaN is absent"
        );
    }

    #[test]
    fn only_the_wanted_topics_are_serialized() {
        let msgs = messages(
            &sample(),
            &CountersSnapshot::default(),
            &ViewModel::default(),
            &|t| t == "/servod/tf",
            5,
        );
        assert_eq!(msgs.len(), 1, "just the transforms");
        assert_eq!(msgs[0].0, "/servod/tf", "topic");
    }

    /// Every "/topic.field…" string of a layout value, recursively.
    fn layout_paths(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::String(s) if s.starts_with("/servod/") => out.push(s.clone()),
            Value::Array(a) => a.iter().for_each(|x| layout_paths(x, out)),
            Value::Object(o) => o.values().for_each(|x| layout_paths(x, out)),
            _ => {}
        }
    }

    #[test]
    fn the_foxglove_layout_names_only_channels_and_fields_that_exist() {
        let layout: Value = serde_json::from_str(include_str!("../foxglove-layout.json"))
            .expect("the layout file is JSON");
        let mut paths = Vec::new();
        layout_paths(&layout, &mut paths);
        assert!(paths.len() >= 10, "the layout plots something: {paths:?}");
        let specs = channel_specs();
        for p in &paths {
            let (topic, field) = match p.find(['.', '{']) {
                Some(i) => (&p[..i], &p[i..]),
                None => (p.as_str(), ""),
            };
            if topic == crate::camera::IMAGE_TOPIC {
                continue; // foxglove.RawImage (protobuf), not a JSON spec
            }
            let spec = specs
                .iter()
                .find(|s| s.topic == topic)
                .unwrap_or_else(|| panic!("{p}: no channel {topic}"));
            let name = field
                .trim_start_matches('.')
                .split(['[', '.', '{'])
                .next()
                .unwrap_or("");
            assert!(
                name.is_empty() || spec.schema["properties"].get(name).is_some(),
                "{p}: {topic} has no field {name:?}"
            );
        }
        let configs = layout["configById"].as_object().expect("configById");
        for (id, config) in configs {
            assert!(
                config.get("title").is_none(),
                "{id}: Foxglove reads the panel title from foxglovePanelTitle"
            );
        }
        for kind in ["3D!", "Image!", "Plot!"] {
            assert!(
                configs.keys().any(|k| k.starts_with(kind)),
                "the layout has a {kind} panel"
            );
        }
    }

    #[test]
    fn foxglove_addresses_need_a_host_and_a_port() {
        assert_eq!(
            parse_addr("127.0.0.1:8765").expect("ok"),
            ("127.0.0.1".to_string(), 8765),
            "IPv4"
        );
        assert_eq!(
            parse_addr("[::1]:8765").expect("ok").0,
            "::1",
            "IPv6 without brackets"
        );
        assert!(parse_addr("8765").is_err(), "no host");
        assert!(parse_addr(":8765").is_err(), "empty host");
        assert!(parse_addr("localhost:http").is_err(), "named port");
    }
}
