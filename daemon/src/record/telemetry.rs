//! The telemetry channel: one JSON object per tick with a JSON Schema, so
//! Foxglove and PlotJuggler plot it as is. NaN and infinities become `null`
//! (JSON has no such numbers); arrays are cut to their valid length.

use serde::Serialize;
use serde_json::json;
use shm_types::{Telemetry, MAX_JOINTS, MAX_POINTS, MAX_WEIGHTS};

/// The JSON form of `shm_types::Telemetry` (units in the field names).
#[derive(Debug, Serialize)]
struct TelemetryJson<'a> {
    tick: u64,
    seq: u64,
    stamp_ns: u64,
    fault: u32,
    scheme: &'a str,
    blend_from: &'a str,
    blend: f64,
    error_norm: f64,
    error_px: f64,
    dq: [f64; MAX_JOINTS],
    q: [f64; MAX_JOINTS],
    joint_limit_distance: [f64; MAX_JOINTS],
    lambda: f64,
    secondary_cost: f64,
    task_rank: u32,
    projector_rank: u32,
    active_constraints: u32,
    weights: &'a [f64],
    alpha: f64,
    compute_ns: u64,
    tick_ns: u64,
    wake_jitter_ns: i64,
    missed_deadlines: u64,
    worst_compute_ns: u64,
    points_px: &'a [[f64; 2]],
    desired_px: &'a [[f64; 2]],
}

/// Writes the JSON of `t` into `out` (cleared first).
pub fn encode(t: &Telemetry, out: &mut Vec<u8>) {
    let n_points = (t.n_points as usize).min(MAX_POINTS);
    let n_weights = (t.n_weights as usize).min(MAX_WEIGHTS);
    let j = TelemetryJson {
        tick: t.tick,
        seq: t.seq,
        stamp_ns: t.stamp_ns,
        fault: t.fault,
        scheme: t.scheme.as_str().unwrap_or(""),
        blend_from: t.blend_from.as_str().unwrap_or(""),
        blend: t.blend,
        error_norm: t.error_norm,
        error_px: t.error_px,
        dq: t.dq,
        q: t.q,
        joint_limit_distance: t.joint_limit_distance,
        lambda: t.lambda,
        secondary_cost: t.secondary_cost,
        task_rank: t.task_rank,
        projector_rank: t.projector_rank,
        active_constraints: t.active_constraints,
        weights: &t.weights[..n_weights],
        alpha: t.alpha,
        compute_ns: t.compute_ns,
        tick_ns: t.tick_ns,
        wake_jitter_ns: t.wake_jitter_ns,
        missed_deadlines: t.missed_deadlines,
        worst_compute_ns: t.worst_compute_ns,
        points_px: &t.points_px[..n_points],
        desired_px: &t.desired_px[..n_points],
    };
    out.clear();
    // Plain numbers and strings into a Vec: serializing cannot fail.
    let _ = serde_json::to_writer(&mut *out, &j);
}

/// The JSON Schema of [`encode`]'s objects.
pub fn schema() -> String {
    let int = |d: &str| json!({ "type": "integer", "description": d });
    let num = |d: &str| json!({ "type": ["number", "null"], "description": d });
    let vec6 = |d: &str| {
        json!({ "type": "array", "items": { "type": ["number", "null"] },
                                 "minItems": 6, "maxItems": 6, "description": d })
    };
    let px = |d: &str| {
        json!({ "type": "array", "description": d, "items": {
        "type": "array", "items": { "type": ["number", "null"] }, "minItems": 2, "maxItems": 2 } })
    };
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "shm_types::Telemetry",
        "description": "servod telemetry, one object per control tick",
        "type": "object",
        "properties": {
            "tick": int("controller tick index"),
            "seq": int("message sequence number"),
            "stamp_ns": int("monotonic time of the tick, ns"),
            "fault": int("fault bits (0 = healthy)"),
            "scheme": { "type": "string", "description": "active scheme" },
            "blend_from": { "type": "string", "description": "scheme blended from ('' when done)" },
            "blend": num("blend factor 0..1"),
            "error_norm": num("task error norm"),
            "error_px": num("RMS image error, px"),
            "dq": vec6("commanded joint velocity, rad/s (m/s prismatic)"),
            "q": vec6("joint position, rad (m prismatic)"),
            "joint_limit_distance": vec6("distance to the nearest joint limit, fraction of range"),
            "lambda": num("gain, 1/s"),
            "secondary_cost": num("secondary task cost"),
            "task_rank": int("rank of the main task Jacobian"),
            "projector_rank": int("rank of the null-space projector"),
            "active_constraints": int("active constraints"),
            "weights": { "type": "array", "items": { "type": ["number", "null"] },
                         "description": "constraint weights" },
            "alpha": num("fusion / weighting factor"),
            "compute_ns": int("control law time, ns"),
            "tick_ns": int("whole tick time, ns"),
            "wake_jitter_ns": int("wake time minus deadline, ns"),
            "missed_deadlines": int("missed deadlines so far"),
            "worst_compute_ns": int("worst control law time so far, ns"),
            "points_px": px("current image points (u, v), px"),
            "desired_px": px("desired image points (u, v), px"),
        },
        "required": ["tick", "stamp_ns", "fault", "scheme", "dq"],
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn telemetry_json_has_the_schema_fields_and_null_for_nan() {
        let mut t = Telemetry {
            tick: 7,
            n_points: 2,
            n_weights: 3,
            error_px: f64::NAN,
            ..Telemetry::default()
        };
        t.scheme = shm_types::FixedText::new("classic");
        let mut out = Vec::new();
        encode(&t, &mut out);
        let v: serde_json::Value = serde_json::from_slice(&out).expect("valid JSON");
        assert_eq!(v["tick"], 7, "tick: {v}");
        assert_eq!(v["scheme"], "classic", "scheme: {v}");
        assert!(v["error_px"].is_null(), "NaN is null: {v}");
        assert_eq!(
            v["points_px"].as_array().map(Vec::len),
            Some(2),
            "cut to n_points"
        );
        assert_eq!(
            v["weights"].as_array().map(Vec::len),
            Some(3),
            "cut to n_weights"
        );
        let schema: serde_json::Value = serde_json::from_str(&schema()).expect("schema JSON");
        let props = schema["properties"].as_object().expect("properties");
        for key in v.as_object().expect("object").keys() {
            assert!(props.contains_key(key), "{key} is described by the schema");
        }
    }
}
