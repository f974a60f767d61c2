//! Foxglove live view: a Foxglove WebSocket server (`foxglove` crate) with
//! one JSON channel per quantity worth plotting, each with a JSON schema so
//! the Foxglove app offers its fields in a Plot panel without any setup.
//!
//! | topic | schema | fields |
//! |---|---|---|
//! | `/servod/error` | `servod.TaskError` | `error_norm`, `error_px` |
//! | `/servod/image_points` | `servod.ImagePoints` | `current[i].u/.v`, `desired[i].u/.v` (px) |
//! | `/servod/joints` | `servod.JointRange` | `fraction[i]` (0 lower limit … 1 upper), `q_rad`, `limit_distance` |
//! | `/servod/weights` | `servod.ConstraintWeights` | `weights[i]` (h_i), `active_constraints`, `alpha` |
//! | `/servod/lambda` | `servod.Gain` | `lambda_per_s`, `scheme`, `blend` |
//! | `/servod/latency` | `servod.LoopLatency` | compute / tick / wake jitter (µs), misses, bridge age and drops |
//! | `/servod/telemetry` | `servod.Telemetry` | the whole `servoctl watch --json` record |
//!
//! Every message also carries `tick` and `stamp_ns` (loop time, monotonic
//! ns) so it can be matched with `servoctl watch --json`. Messages are only
//! serialized for channels that have a subscriber. Non-finite numbers are
//! `null`.

use crate::feed::{CountersSnapshot, Sample};
use anyhow::{anyhow, Context, Result};
use client::output::TelemetryRecord;
use foxglove::{ChannelBuilder, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use serde::Serialize;
use serde_json::{json, Value};
use shm_types::{Telemetry, MAX_JOINTS};
use std::sync::Arc;

/// A point in the image, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Uv {
    pub u: f64,
    pub v: f64,
}

/// `/servod/error`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskError {
    pub tick: u64,
    pub stamp_ns: u64,
    /// ‖e‖ of the main task (normalized image units for IBVS).
    pub error_norm: f64,
    /// RMS feature error, px (null when the task is not in the image).
    pub error_px: f64,
}

/// `/servod/image_points`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImagePoints {
    pub tick: u64,
    pub stamp_ns: u64,
    pub current: Vec<Uv>,
    pub desired: Vec<Uv>,
}

/// `/servod/joints`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointRange {
    pub tick: u64,
    pub stamp_ns: u64,
    /// (q − q_min) / (q_max − q_min): 0 at the lower limit, 1 at the upper
    /// (null until the plant's limits are known).
    pub fraction: Vec<Option<f64>>,
    pub q_rad: Vec<f64>,
    /// Distance to the nearest limit as a fraction of the range (0.5 = middle).
    pub limit_distance: Vec<f64>,
}

/// `/servod/weights`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintWeights {
    pub tick: u64,
    pub stamp_ns: u64,
    /// h_i of the fusion / weighted schemes (joints, then image u,v, then markers).
    pub weights: Vec<f64>,
    pub active_constraints: u32,
    /// Local-minimum escape factor α (1 when unused).
    pub alpha: f64,
}

/// `/servod/lambda`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gain {
    pub tick: u64,
    pub stamp_ns: u64,
    pub lambda_per_s: f64,
    pub scheme: String,
    /// Blend factor of a switch in progress (1 = done).
    pub blend: f64,
}

/// `/servod/latency`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopLatency {
    pub tick: u64,
    pub stamp_ns: u64,
    pub compute_us: f64,
    pub tick_us: f64,
    pub wake_jitter_us: f64,
    pub worst_compute_us: f64,
    pub missed_deadlines: u64,
    /// From the loop's stamp to the bridge reading the sample, µs.
    pub bridge_age_us: f64,
    /// Telemetry samples the bridge never saw (it fell behind the loop).
    pub bridge_missed: u64,
    /// Samples the bridge dropped because its publisher was behind.
    pub bridge_dropped: u64,
}

fn uv(points: &[[f64; 2]]) -> Vec<Uv> {
    points.iter().map(|p| Uv { u: p[0], v: p[1] }).collect()
}

impl TaskError {
    pub fn new(t: &Telemetry) -> Self {
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            error_norm: t.error_norm,
            error_px: t.error_px,
        }
    }
}

impl ImagePoints {
    pub fn new(t: &Telemetry) -> Self {
        let n = (t.n_points as usize).min(t.points_px.len());
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            current: uv(&t.points_px[..n]),
            desired: uv(&t.desired_px[..n]),
        }
    }
}

impl JointRange {
    pub fn new(s: &Sample) -> Self {
        let t = &s.telemetry;
        let n = s.limits.map_or(MAX_JOINTS, |l| l.n_joints);
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            fraction: (0..n)
                .map(|i| s.limits.and_then(|l| l.fraction(i, t.q[i])))
                .collect(),
            q_rad: t.q[..n].to_vec(),
            limit_distance: t.joint_limit_distance[..n].to_vec(),
        }
    }
}

impl ConstraintWeights {
    pub fn new(t: &Telemetry) -> Self {
        let n = (t.n_weights as usize).min(t.weights.len());
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            weights: t.weights[..n].to_vec(),
            active_constraints: t.active_constraints,
            alpha: t.alpha,
        }
    }
}

impl Gain {
    pub fn new(t: &Telemetry) -> Self {
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            lambda_per_s: t.lambda,
            scheme: t.scheme.to_string(),
            blend: t.blend,
        }
    }
}

impl LoopLatency {
    pub fn new(s: &Sample, counters: &CountersSnapshot) -> Self {
        let t = &s.telemetry;
        let us = |ns: u64| ns as f64 * 1e-3;
        Self {
            tick: t.tick,
            stamp_ns: t.stamp_ns,
            compute_us: us(t.compute_ns),
            tick_us: us(t.tick_ns),
            wake_jitter_us: t.wake_jitter_ns as f64 * 1e-3,
            worst_compute_us: us(t.worst_compute_ns),
            missed_deadlines: t.missed_deadlines,
            bridge_age_us: us(s.received_ns.saturating_sub(t.stamp_ns)),
            bridge_missed: counters.missed,
            bridge_dropped: counters.handoff_dropped,
        }
    }
}

// ---------------------------------------------------------------- schemas

fn number() -> Value {
    json!({"type": "number"})
}
fn nullable_number() -> Value {
    json!({"type": ["number", "null"]})
}
fn integer() -> Value {
    json!({"type": "integer"})
}
fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}
fn stamped(
    title: &str,
    description: &str,
    mut properties: serde_json::Map<String, Value>,
) -> Value {
    properties.insert(
        "tick".into(),
        json!({"type": "integer", "description": "loop tick"}),
    );
    properties.insert(
        "stamp_ns".into(),
        json!({"type": "integer", "description": "loop time of the tick, monotonic ns"}),
    );
    let required: Vec<&String> = properties.keys().collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn props(pairs: &[(&str, Value)]) -> serde_json::Map<String, Value> {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect()
}

/// One channel of the live view: topic, schema name, JSON schema.
pub struct ChannelSpec {
    pub topic: &'static str,
    pub schema_name: &'static str,
    pub schema: Value,
}

/// Every channel, in the order of the table above.
pub fn channel_specs() -> Vec<ChannelSpec> {
    let uv = json!({
        "type": "object",
        "properties": {"u": {"type": "number"}, "v": {"type": "number"}},
        "required": ["u", "v"]
    });
    vec![
        ChannelSpec {
            topic: "/servod/error",
            schema_name: "servod.TaskError",
            schema: stamped(
                "servod.TaskError",
                "Error of the main task",
                props(&[
                    ("error_norm", nullable_number()),
                    ("error_px", nullable_number()),
                ]),
            ),
        },
        ChannelSpec {
            topic: "/servod/image_points",
            schema_name: "servod.ImagePoints",
            schema: stamped(
                "servod.ImagePoints",
                "Current and desired image points, px",
                props(&[("current", array(uv.clone())), ("desired", array(uv))]),
            ),
        },
        ChannelSpec {
            topic: "/servod/joints",
            schema_name: "servod.JointRange",
            schema: stamped(
                "servod.JointRange",
                "Joint positions as a fraction of their range (0 lower limit, 1 upper)",
                props(&[
                    ("fraction", array(nullable_number())),
                    ("q_rad", array(nullable_number())),
                    ("limit_distance", array(nullable_number())),
                ]),
            ),
        },
        ChannelSpec {
            topic: "/servod/weights",
            schema_name: "servod.ConstraintWeights",
            schema: stamped(
                "servod.ConstraintWeights",
                "Constraint weights h_i, active constraints, escape factor alpha",
                props(&[
                    ("weights", array(nullable_number())),
                    ("active_constraints", integer()),
                    ("alpha", nullable_number()),
                ]),
            ),
        },
        ChannelSpec {
            topic: "/servod/lambda",
            schema_name: "servod.Gain",
            schema: stamped(
                "servod.Gain",
                "Gain lambda (1/s) of the active scheme",
                props(&[
                    ("lambda_per_s", nullable_number()),
                    ("scheme", json!({"type": "string"})),
                    ("blend", nullable_number()),
                ]),
            ),
        },
        ChannelSpec {
            topic: "/servod/latency",
            schema_name: "servod.LoopLatency",
            schema: stamped(
                "servod.LoopLatency",
                "Loop timing counters (µs) and the bridge's own lag and drops",
                props(&[
                    ("compute_us", number()),
                    ("tick_us", number()),
                    ("wake_jitter_us", number()),
                    ("worst_compute_us", number()),
                    ("missed_deadlines", integer()),
                    ("bridge_age_us", number()),
                    ("bridge_missed", integer()),
                    ("bridge_dropped", integer()),
                ]),
            ),
        },
        ChannelSpec {
            topic: "/servod/telemetry",
            schema_name: "servod.Telemetry",
            schema: telemetry_schema(),
        },
    ]
}

/// Schema of the `servoctl watch --json` record.
fn telemetry_schema() -> Value {
    let strings = array(json!({"type": "string"}));
    let pair = json!({"type": "array", "items": {"type": ["number", "null"]}, "minItems": 2, "maxItems": 2});
    let p = props(&[
        ("seq", integer()),
        ("scheme", json!({"type": "string"})),
        ("blend_from", json!({"type": "string"})),
        ("blend", nullable_number()),
        ("fault_bits", integer()),
        ("faults", strings),
        ("error_norm", nullable_number()),
        ("error_px", nullable_number()),
        ("lambda_per_s", nullable_number()),
        ("secondary_cost", nullable_number()),
        ("task_rank", integer()),
        ("projector_rank", integer()),
        ("active_constraints", integer()),
        ("weights", array(nullable_number())),
        ("alpha", nullable_number()),
        ("compute_ns", integer()),
        ("tick_ns", integer()),
        ("wake_jitter_ns", integer()),
        ("missed_deadlines", integer()),
        ("worst_compute_ns", integer()),
        ("q_rad", array(nullable_number())),
        ("dq_rad_per_s", array(nullable_number())),
        ("joint_limit_distance", array(nullable_number())),
        ("points_px", array(pair.clone())),
        ("desired_px", array(pair)),
    ]);
    stamped(
        "servod.Telemetry",
        "One servod telemetry record, as `servoctl watch --json` prints it",
        p,
    )
}

// ---------------------------------------------------------------- server

/// The running server and its channels (same order as `channel_specs`).
pub struct Live {
    _server: WebSocketServerHandle,
    /// The server and the channels only hold weak references to it.
    _context: Arc<foxglove::Context>,
    channels: Vec<Arc<RawChannel>>,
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
    /// Starts the server on `addr` ("host:port") for namespace `namespace`.
    pub fn start(addr: &str, namespace: &str) -> Result<Self> {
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
        let server = WebSocketServer::new()
            .name(format!("servod-bridge ({namespace})"))
            .bind(host, port)
            .context(&context)
            .start_blocking()
            .map_err(|e| anyhow!("{e}"))
            .with_context(|| format!("--foxglove {addr}: cannot start the WebSocket server"))?;
        let port = server.port();
        Ok(Self {
            _server: server,
            _context: context,
            channels,
            port,
        })
    }

    /// Logs one sample on every channel that has a subscriber.
    pub fn log(&self, s: &Sample, counters: &CountersSnapshot) {
        let t = &s.telemetry;
        for (i, channel) in self.channels.iter().enumerate() {
            if !channel.has_sinks() {
                continue;
            }
            let bytes = match i {
                0 => serde_json::to_vec(&TaskError::new(t)),
                1 => serde_json::to_vec(&ImagePoints::new(t)),
                2 => serde_json::to_vec(&JointRange::new(s)),
                3 => serde_json::to_vec(&ConstraintWeights::new(t)),
                4 => serde_json::to_vec(&Gain::new(t)),
                5 => serde_json::to_vec(&LoopLatency::new(s, counters)),
                _ => serde_json::to_vec(&TelemetryRecord::from(t)),
            };
            if let Ok(bytes) = bytes {
                channel.log(&bytes);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::feed::JointLimits;
    use shm_types::FixedText;
    use std::collections::BTreeSet;

    fn sample() -> Sample {
        let mut t = Telemetry {
            tick: 42,
            stamp_ns: 1_000_000,
            scheme: FixedText::new("fusion"),
            n_points: 2,
            n_weights: 3,
            lambda: 0.8,
            compute_ns: 12_000,
            error_px: f64::NAN,
            ..Telemetry::default()
        };
        t.points_px[0] = [1.0, 2.0];
        t.points_px[1] = [3.0, 4.0];
        t.desired_px[0] = [5.0, 6.0];
        t.desired_px[1] = [7.0, 8.0];
        t.weights[..3].copy_from_slice(&[0.0, 0.5, 1.0]);
        t.q = [0.0, 1.0, -1.0, 0.0, 0.0, 0.0, 0.0];
        Sample {
            telemetry: t,
            limits: Some(JointLimits {
                n_joints: 6,
                q_min: [-2.0; MAX_JOINTS],
                q_max: [2.0; MAX_JOINTS],
            }),
            received_ns: 1_250_000,
        }
    }

    fn keys(v: &Value) -> BTreeSet<String> {
        v.as_object()
            .map(|o| o.keys().cloned().collect())
            .unwrap_or_default()
    }

    /// Every message has exactly the properties its schema lists.
    #[test]
    fn every_message_has_exactly_the_fields_of_its_schema() {
        let s = sample();
        let c = CountersSnapshot::default();
        let t = &s.telemetry;
        let messages = [
            serde_json::to_value(TaskError::new(t)),
            serde_json::to_value(ImagePoints::new(t)),
            serde_json::to_value(JointRange::new(&s)),
            serde_json::to_value(ConstraintWeights::new(t)),
            serde_json::to_value(Gain::new(t)),
            serde_json::to_value(LoopLatency::new(&s, &c)),
            serde_json::to_value(TelemetryRecord::from(t)),
        ];
        let specs = channel_specs();
        assert_eq!(specs.len(), messages.len(), "one message kind per channel");
        for (spec, m) in specs.iter().zip(messages) {
            let m = m.expect("serializes");
            assert_eq!(
                keys(&m),
                keys(&spec.schema["properties"]),
                "{}: message fields vs schema properties",
                spec.topic
            );
            assert_eq!(spec.schema["title"], spec.schema_name, "{}", spec.topic);
        }
    }

    #[test]
    fn messages_carry_the_values_of_the_sample() {
        let s = sample();
        let p = ImagePoints::new(&s.telemetry);
        assert_eq!(p.current[1], Uv { u: 3.0, v: 4.0 }, "current point 2");
        assert_eq!(p.desired[0], Uv { u: 5.0, v: 6.0 }, "desired point 1");
        let j = JointRange::new(&s);
        assert_eq!(j.fraction[0], Some(0.5), "q = 0 in [-2, 2]");
        assert_eq!(j.fraction[1], Some(0.75), "q = 1 in [-2, 2]");
        let w = ConstraintWeights::new(&s.telemetry);
        assert_eq!(w.weights, vec![0.0, 0.5, 1.0], "n_weights entries");
        let l = LoopLatency::new(&s, &CountersSnapshot::default());
        assert_eq!(l.compute_us, 12.0, "ns → µs");
        assert_eq!(l.bridge_age_us, 250.0, "received − stamp");
        let e = serde_json::to_value(TaskError::new(&s.telemetry)).expect("json");
        assert!(e["error_px"].is_null(), "NaN is null");
    }

    #[test]
    fn joint_fractions_are_null_until_the_limits_are_known() {
        let mut s = sample();
        s.limits = None;
        let j = JointRange::new(&s);
        assert_eq!(j.fraction.len(), MAX_JOINTS, "one per joint");
        assert!(j.fraction.iter().all(Option::is_none), "all null");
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
            let (topic, field) = p.split_once('.').unwrap_or((p.as_str(), ""));
            let spec = specs
                .iter()
                .find(|s| s.topic == topic)
                .unwrap_or_else(|| panic!("{p}: no channel {topic}"));
            let name = field.split(['[', '.']).next().unwrap_or("");
            assert!(
                name.is_empty() || spec.schema["properties"].get(name).is_some(),
                "{p}: {topic} has no field {name:?}"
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
