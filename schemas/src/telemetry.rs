//! `/servod/telemetry` (`servod.Telemetry`): one servod telemetry sample as
//! `servoctl watch --json` prints it, live (bridge) and recorded alike.
//! Units are in the field names; a value that is not a number (NaN: no
//! image task, no secondary cost) is an absent field, never `null`.

use crate::names::fault_names;
use crate::schema::{self, finite};
use crate::wire::WireError;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use shm_types::{FixedText, Telemetry, MAX_JOINTS, MAX_POINTS, MAX_WEIGHTS};

/// A point in the image, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pixel {
    pub u: f64,
    pub v: f64,
}

impl Pixel {
    pub fn from_uv(p: &[f64; 2]) -> Self {
        Self { u: p[0], v: p[1] }
    }

    /// Schema of a `Pixel` object.
    pub fn schema(description: &str) -> Value {
        schema::object(
            description,
            &[
                ("u", schema::number("column, px")),
                ("v", schema::number("row, px")),
            ],
            &[],
        )
    }
}

/// Pixels of the first `n` points (clamped to `MAX_POINTS`).
pub fn pixels(points: &[[f64; 2]], n: u32) -> Vec<Pixel> {
    let n = (n as usize).min(MAX_POINTS).min(points.len());
    points[..n].iter().map(Pixel::from_uv).collect()
}

/// One line of `servoctl watch --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TelemetryRecord {
    pub seq: u64,
    pub stamp_ns: u64,
    pub tick: u64,
    pub scheme: String,
    pub blend_from: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blend: Option<f64>,
    pub fault_bits: u32,
    pub faults: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_norm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_px: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda_per_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub secondary_cost: Option<f64>,
    pub task_rank: u32,
    pub projector_rank: u32,
    pub active_constraints: u32,
    pub weights: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    pub compute_ns: u64,
    pub tick_ns: u64,
    pub wake_jitter_ns: i64,
    pub missed_deadlines: u64,
    pub worst_compute_ns: u64,
    pub q_rad: [f64; MAX_JOINTS],
    pub dq_rad_per_s: [f64; MAX_JOINTS],
    pub joint_limit_distance: [f64; MAX_JOINTS],
    pub points_px: Vec<Pixel>,
    pub desired_px: Vec<Pixel>,
}

impl From<&Telemetry> for TelemetryRecord {
    fn from(t: &Telemetry) -> Self {
        let n_w = (t.n_weights as usize).min(t.weights.len());
        Self {
            seq: t.seq,
            stamp_ns: t.stamp_ns,
            tick: t.tick,
            scheme: t.scheme.to_string(),
            blend_from: t.blend_from.to_string(),
            blend: finite(t.blend),
            fault_bits: t.fault,
            faults: fault_names(t.fault).into_iter().map(String::from).collect(),
            error_norm: finite(t.error_norm),
            error_px: finite(t.error_px),
            lambda_per_s: finite(t.lambda),
            secondary_cost: finite(t.secondary_cost),
            task_rank: t.task_rank,
            projector_rank: t.projector_rank,
            active_constraints: t.active_constraints,
            weights: t.weights[..n_w].to_vec(),
            alpha: finite(t.alpha),
            compute_ns: t.compute_ns,
            tick_ns: t.tick_ns,
            wake_jitter_ns: t.wake_jitter_ns,
            missed_deadlines: t.missed_deadlines,
            worst_compute_ns: t.worst_compute_ns,
            q_rad: t.q,
            dq_rad_per_s: t.dq,
            joint_limit_distance: t.joint_limit_distance,
            points_px: pixels(&t.points_px, t.n_points),
            desired_px: pixels(&t.desired_px, t.n_points),
        }
    }
}

fn text<const N: usize>(s: &str, what: &str) -> Result<FixedText<N>, WireError> {
    if s.len() > N {
        return Err(WireError(format!(
            "{what} {s:?} is longer than {N} bytes (the limit of the payload)"
        )));
    }
    Ok(FixedText::new(s))
}

impl TelemetryRecord {
    /// The payload, refusing counts beyond the arrays; absent values are NaN.
    pub fn to_telemetry(&self) -> Result<Telemetry, WireError> {
        if self.weights.len() > MAX_WEIGHTS {
            return Err(WireError(format!(
                "{} weights, at most {MAX_WEIGHTS}",
                self.weights.len()
            )));
        }
        if self.points_px.len() > MAX_POINTS || self.desired_px.len() != self.points_px.len() {
            return Err(WireError(format!(
                "{} points and {} desired points: both must be equal and at most {MAX_POINTS}",
                self.points_px.len(),
                self.desired_px.len()
            )));
        }
        let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        let mut t = Telemetry {
            fault: self.fault_bits,
            seq: self.seq,
            stamp_ns: self.stamp_ns,
            tick: self.tick,
            scheme: text(&self.scheme, "scheme")?,
            blend_from: text(&self.blend_from, "blend_from")?,
            blend: nan(self.blend),
            error_norm: nan(self.error_norm),
            error_px: nan(self.error_px),
            dq: self.dq_rad_per_s,
            q: self.q_rad,
            joint_limit_distance: self.joint_limit_distance,
            lambda: nan(self.lambda_per_s),
            secondary_cost: nan(self.secondary_cost),
            task_rank: self.task_rank,
            projector_rank: self.projector_rank,
            active_constraints: self.active_constraints,
            n_weights: self.weights.len() as u32,
            alpha: nan(self.alpha),
            compute_ns: self.compute_ns,
            tick_ns: self.tick_ns,
            wake_jitter_ns: self.wake_jitter_ns,
            missed_deadlines: self.missed_deadlines,
            worst_compute_ns: self.worst_compute_ns,
            n_points: self.points_px.len() as u32,
            ..Telemetry::default()
        };
        t.weights[..self.weights.len()].copy_from_slice(&self.weights);
        for (p, v) in t.points_px.iter_mut().zip(&self.points_px) {
            *p = [v.u, v.v];
        }
        for (p, v) in t.desired_px.iter_mut().zip(&self.desired_px) {
            *p = [v.u, v.v];
        }
        Ok(t)
    }

    /// The JSON Schema of the record (`servod.Telemetry`).
    pub fn schema() -> Value {
        use schema::{array, integer, number, numbers, string, unsigned};
        let props = vec![
            ("seq", unsigned("message sequence number")),
            ("tick", unsigned("loop tick")),
            (
                "stamp_ns",
                unsigned("loop time of the tick, CLOCK_MONOTONIC ns"),
            ),
            ("scheme", string("active scheme")),
            (
                "blend_from",
                string("scheme blended from (empty when done)"),
            ),
            ("blend", number("blend factor 0..1 of a switch (1 = done)")),
            ("fault_bits", unsigned("fault bits (0 = healthy)")),
            (
                "faults",
                array(json!({"type": "string"}), "names of the set fault bits"),
            ),
            (
                "error_norm",
                number("task error norm (absent without a task)"),
            ),
            (
                "error_px",
                number("RMS image error, px (absent without an image task)"),
            ),
            ("lambda_per_s", number("gain, 1/s")),
            (
                "secondary_cost",
                number("secondary task cost (absent when unused)"),
            ),
            ("task_rank", unsigned("rank of the main task Jacobian")),
            (
                "projector_rank",
                unsigned("rank of the null-space projector"),
            ),
            ("active_constraints", unsigned("active constraints")),
            ("weights", numbers("constraint weights h_i")),
            (
                "alpha",
                number("local-minimum escape factor (1 when unused)"),
            ),
            ("compute_ns", unsigned("control law time, ns")),
            ("tick_ns", unsigned("whole tick time, ns")),
            ("wake_jitter_ns", integer("wake time minus deadline, ns")),
            ("missed_deadlines", unsigned("missed deadlines so far")),
            (
                "worst_compute_ns",
                unsigned("worst control law time so far, ns"),
            ),
            ("q_rad", numbers("joint positions, rad (m prismatic)")),
            (
                "dq_rad_per_s",
                numbers("commanded joint velocities, rad/s (m/s prismatic)"),
            ),
            (
                "joint_limit_distance",
                numbers("distance to the nearest joint limit, fraction of the range"),
            ),
            (
                "points_px",
                array(
                    Pixel::schema("current image point"),
                    "current image points, px",
                ),
            ),
            (
                "desired_px",
                array(
                    Pixel::schema("desired image point"),
                    "desired image points, px",
                ),
            ),
        ];
        schema::root(
            "servod.Telemetry",
            "One servod telemetry sample, as `servoctl watch --json` prints it",
            &props,
            &[
                "blend",
                "error_norm",
                "error_px",
                "lambda_per_s",
                "secondary_cost",
                "alpha",
            ],
        )
    }
}

/// The JSON of one telemetry sample: exactly one line of `servoctl watch --json`.
pub fn to_json(t: &Telemetry) -> Vec<u8> {
    // A struct of numbers, strings and vectors always serializes.
    serde_json::to_vec(&TelemetryRecord::from(t)).unwrap_or_default()
}

/// A telemetry sample from its `servoctl watch --json` line.
pub fn from_json(bytes: &[u8]) -> Result<Telemetry, WireError> {
    let record: TelemetryRecord = serde_json::from_slice(bytes)
        .map_err(|e| WireError(format!("telemetry is not a watch --json record: {e}")))?;
    record.to_telemetry()
}
