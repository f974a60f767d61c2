//! JSON forms of the control requests, responses and telemetry that leave the
//! machine (Zenoh, through `servod-bridge`), and of the lines that
//! `servod-bridge remote` hands back to `servoctl --remote`.
//!
//! Shared memory carries the `#[repr(C)]` payloads of `shm_types`; a network
//! carries these instead: named fields and named codes, independent of
//! layout, padding and endianness, readable by any Zenoh client
//! (`{"request": "switch", "name": "gpm", ...}`). Every conversion is
//! checked: an unknown code, a text longer than its `FixedText` or a count
//! beyond its array is refused, never truncated.
//!
//! Numbers go through [`Num`], which keeps NaN and ±∞ (as the strings
//! `"nan"`, `"inf"`, `"-inf"`) so that a parameter range `[0, ∞]` reads back
//! exactly. Telemetry is the one exception: its JSON is the record of
//! `servoctl watch --json` ([`crate::telemetry::TelemetryRecord`]), where a
//! non-finite value is an absent field; [`telemetry_from_json`] reads it as NaN.

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};
use shm_types::{
    ControlRequest, ControlResponse, FixedText, ParamInfo, RequestCode, ResponseCode,
    StatusSnapshot, FORMAT_VERSION,
};
use std::fmt;

/// Why a JSON message cannot become a payload (or the other way round).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WireError(pub String);

impl fmt::Display for WireError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for WireError {}

fn err(message: impl Into<String>) -> WireError {
    WireError(message.into())
}

// ---------------------------------------------------------------- numbers

/// An `f64` that survives JSON: finite values as numbers, NaN and ±∞ as the
/// strings `"nan"`, `"inf"`, `"-inf"`; `null` reads as NaN.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Num(pub f64);

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        if v.is_finite() {
            s.serialize_f64(v)
        } else if v.is_nan() {
            s.serialize_str("nan")
        } else if v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct NumVisitor;
        impl Visitor<'_> for NumVisitor {
            type Value = Num;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number, null, \"nan\", \"inf\" or \"-inf\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
                Ok(Num(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
                Ok(Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
                Ok(Num(v as f64))
            }
            fn visit_unit<E: de::Error>(self) -> Result<Num, E> {
                Ok(Num(f64::NAN))
            }
            fn visit_none<E: de::Error>(self) -> Result<Num, E> {
                Ok(Num(f64::NAN))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Num, E> {
                match v {
                    "nan" => Ok(Num(f64::NAN)),
                    "inf" => Ok(Num(f64::INFINITY)),
                    "-inf" => Ok(Num(f64::NEG_INFINITY)),
                    other => Err(E::invalid_value(de::Unexpected::Str(other), &self)),
                }
            }
        }
        d.deserialize_any(NumVisitor)
    }
}

fn nums<const N: usize>(v: [f64; N]) -> [Num; N] {
    v.map(Num)
}

fn floats<const N: usize>(v: [Num; N]) -> [f64; N] {
    v.map(|n| n.0)
}

/// Text into a `FixedText<N>`, refusing what does not fit.
fn text<const N: usize>(s: &str, what: &str) -> Result<FixedText<N>, WireError> {
    if s.len() > N {
        return Err(err(format!(
            "{what} {s:?} is longer than {N} bytes (the limit of the payload)"
        )));
    }
    Ok(FixedText::new(s))
}

/// A `FixedText` as a `String`, refusing invalid payload text.
fn string<const N: usize>(t: &FixedText<N>, what: &str) -> Result<String, WireError> {
    t.as_str()
        .map(str::to_string)
        .ok_or_else(|| err(format!("{what} is not valid text")))
}

fn check_version(v: u32, what: &str) -> Result<(), WireError> {
    if v == FORMAT_VERSION {
        Ok(())
    } else {
        Err(err(format!(
            "{what} has format version {v}, this build speaks {FORMAT_VERSION}: update servoctl and servod-bridge to the same release"
        )))
    }
}

// ---------------------------------------------------------------- codes

/// The JSON name of a request code.
pub fn request_name(code: RequestCode) -> &'static str {
    match code {
        RequestCode::Status => "status",
        RequestCode::Switch => "switch",
        RequestCode::SetGain => "set_gain",
        RequestCode::SetTarget => "set_target",
        RequestCode::GetParam => "get_param",
        RequestCode::SetParam => "set_param",
    }
}

/// The JSON name of a response code.
pub fn response_name(code: ResponseCode) -> &'static str {
    match code {
        ResponseCode::Ok => "ok",
        ResponseCode::UnknownScheme => "unknown_scheme",
        ResponseCode::UnknownParameter => "unknown_parameter",
        ResponseCode::OutOfRange => "out_of_range",
        ResponseCode::NotFinite => "not_finite",
        ResponseCode::Malformed => "malformed",
        ResponseCode::Refused => "refused",
    }
}

fn request_code(name: &str) -> Result<RequestCode, WireError> {
    RequestCode::ALL
        .iter()
        .copied()
        .find(|c| request_name(*c) == name)
        .ok_or_else(|| {
            let known: Vec<&str> = RequestCode::ALL.iter().map(|c| request_name(*c)).collect();
            err(format!(
                "unknown request {name:?}; known: {}",
                known.join(", ")
            ))
        })
}

fn response_code(name: &str) -> Result<ResponseCode, WireError> {
    ResponseCode::ALL
        .iter()
        .copied()
        .find(|c| response_name(*c) == name)
        .ok_or_else(|| err(format!("unknown response code {name:?}")))
}

// ---------------------------------------------------------------- requests

/// A `ControlRequest` on the network (`servod/<ns>/control`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RequestJson {
    pub format_version: u32,
    /// `status`, `switch`, `set_gain`, `set_target`, `get_param`, `set_param`.
    pub request: String,
    /// Client-chosen id, echoed in the response.
    #[serde(default)]
    pub id: u64,
    /// Scheme name, or "scheme.param" for `set_param`.
    #[serde(default)]
    pub name: String,
    /// `set_gain` (1/s) and `set_param` (in the parameter's unit).
    #[serde(default)]
    pub value: Num,
    /// `get_param`: parameter index.
    #[serde(default)]
    pub index: u32,
    /// `set_target`: t_x, t_y, t_z (m), θu_x, θu_y, θu_z (rad).
    #[serde(default)]
    pub values: [Num; 6],
    /// `set_param` of a choice parameter: the choice name.
    #[serde(default)]
    pub choice: String,
    /// Access token the bridge checks (omitted when empty).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub token: String,
}

impl RequestJson {
    /// The JSON form of a request (its code must be known).
    pub fn from_request(r: &ControlRequest) -> Result<Self, WireError> {
        let code = RequestCode::try_from(r.code).map_err(|e| err(e.to_string()))?;
        Ok(Self {
            format_version: r.format_version,
            request: request_name(code).to_string(),
            id: r.id,
            name: string(&r.name, "name")?,
            value: Num(r.value),
            index: r.index,
            values: nums(r.values),
            choice: string(&r.choice, "choice")?,
            token: string(&r.token, "token")?,
        })
    }

    /// The payload, refusing other format versions, unknown requests and
    /// texts longer than the payload holds.
    pub fn to_request(&self) -> Result<ControlRequest, WireError> {
        check_version(self.format_version, "the request")?;
        let code = request_code(&self.request)?;
        Ok(ControlRequest {
            format_version: FORMAT_VERSION,
            code: code.code(),
            id: self.id,
            name: text(&self.name, "name")?,
            _pad0: 0,
            value: self.value.0,
            index: self.index,
            _pad: 0,
            values: floats(self.values),
            choice: text(&self.choice, "choice")?,
            token: text(&self.token, "token")?,
        })
    }
}

// ---------------------------------------------------------------- responses

/// A `StatusSnapshot` on the network.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusJson {
    pub scheme: String,
    pub fault: u32,
    pub lockstep: u32,
    pub ticks: u64,
    pub missed_deadlines: u64,
    pub worst_compute_ns: u64,
    pub rejected_samples: u64,
    pub fault_ticks: u64,
    pub lambda: Num,
    pub error_norm: Num,
    pub error_px: Num,
    pub period_ns: u64,
    pub uptime_ns: u64,
    pub pid: u32,
    pub rt_granted: u32,
    pub rt_requested: u32,
    pub target: [Num; 6],
}

impl StatusJson {
    pub fn from_snapshot(s: &StatusSnapshot) -> Result<Self, WireError> {
        Ok(Self {
            scheme: string(&s.scheme, "status.scheme")?,
            fault: s.fault,
            lockstep: s.lockstep,
            ticks: s.ticks,
            missed_deadlines: s.missed_deadlines,
            worst_compute_ns: s.worst_compute_ns,
            rejected_samples: s.rejected_samples,
            fault_ticks: s.fault_ticks,
            lambda: Num(s.lambda),
            error_norm: Num(s.error_norm),
            error_px: Num(s.error_px),
            period_ns: s.period_ns,
            uptime_ns: s.uptime_ns,
            pid: s.pid,
            rt_granted: s.rt_granted,
            rt_requested: s.rt_requested,
            target: nums(s.target),
        })
    }

    pub fn to_snapshot(&self) -> Result<StatusSnapshot, WireError> {
        Ok(StatusSnapshot {
            scheme: text(&self.scheme, "status.scheme")?,
            fault: self.fault,
            lockstep: self.lockstep,
            _pad0: 0,
            ticks: self.ticks,
            missed_deadlines: self.missed_deadlines,
            worst_compute_ns: self.worst_compute_ns,
            rejected_samples: self.rejected_samples,
            fault_ticks: self.fault_ticks,
            lambda: self.lambda.0,
            error_norm: self.error_norm.0,
            error_px: self.error_px.0,
            period_ns: self.period_ns,
            uptime_ns: self.uptime_ns,
            pid: self.pid,
            rt_granted: self.rt_granted,
            rt_requested: self.rt_requested,
            _pad: 0,
            target: floats(self.target),
            ..StatusSnapshot::default()
        })
    }
}

/// A `ParamInfo` on the network.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ParamJson {
    pub name: String,
    pub unit: String,
    pub help: String,
    pub value: Num,
    pub default: Num,
    pub min: Num,
    pub max: Num,
    pub index: u32,
    pub count: u32,
}

impl ParamJson {
    pub fn from_param(p: &ParamInfo) -> Result<Self, WireError> {
        Ok(Self {
            name: string(&p.name, "param.name")?,
            unit: string(&p.unit, "param.unit")?,
            help: string(&p.help, "param.help")?,
            value: Num(p.value),
            default: Num(p.default_value),
            min: Num(p.min),
            max: Num(p.max),
            index: p.index,
            count: p.count,
        })
    }

    pub fn to_param(&self) -> Result<ParamInfo, WireError> {
        Ok(ParamInfo {
            name: text(&self.name, "param.name")?,
            unit: text(&self.unit, "param.unit")?,
            help: text(&self.help, "param.help")?,
            _pad: 0,
            value: self.value.0,
            default_value: self.default.0,
            min: self.min.0,
            max: self.max.0,
            index: self.index,
            count: self.count,
        })
    }
}

/// A `ControlResponse` on the network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResponseJson {
    pub format_version: u32,
    /// `ok`, `unknown_scheme`, `unknown_parameter`, `out_of_range`,
    /// `not_finite`, `malformed`, `refused`.
    pub code: String,
    pub id: u64,
    pub applied_tick: u64,
    pub message: String,
    pub status: StatusJson,
    pub param: ParamJson,
}

impl ResponseJson {
    pub fn from_response(r: &ControlResponse) -> Result<Self, WireError> {
        let code = ResponseCode::try_from(r.code).map_err(|e| err(e.to_string()))?;
        Ok(Self {
            format_version: r.format_version,
            code: response_name(code).to_string(),
            id: r.id,
            applied_tick: r.applied_tick,
            message: string(&r.message, "message")?,
            status: StatusJson::from_snapshot(&r.status)?,
            param: ParamJson::from_param(&r.param)?,
        })
    }

    pub fn to_response(&self) -> Result<ControlResponse, WireError> {
        check_version(self.format_version, "the response")?;
        Ok(ControlResponse {
            format_version: FORMAT_VERSION,
            code: response_code(&self.code)?.code(),
            id: self.id,
            applied_tick: self.applied_tick,
            message: text(&self.message, "message")?,
            _pad: 0,
            status: self.status.to_snapshot()?,
            param: self.param.to_param()?,
        })
    }

    /// A response that answers request `id` with `code` and `message` only
    /// (the bridge's own refusals). A message longer than the payload's 240
    /// bytes is cut at a character boundary.
    pub fn refusal(id: u64, code: ResponseCode, message: &str) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            code: response_name(code).to_string(),
            id,
            applied_tick: 0,
            message: FixedText::<240>::new(message).to_string(),
            status: StatusJson::default(),
            param: ParamJson::default(),
        }
    }
}

// ---------------------------------------------------------------- telemetry

/// A telemetry sample from its `servoctl watch --json` line.
pub use crate::telemetry::from_json as telemetry_from_json;
/// The JSON of one telemetry sample: exactly one line of `servoctl watch --json`.
pub use crate::telemetry::to_json as telemetry_to_json;

// ---------------------------------------------------------------- helper lines

/// An error that is not a refusal: nothing serves the namespace, the bridge
/// is unreachable, the daemon behind it does not answer. `servoctl` exits 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoteError {
    pub message: String,
}

impl fmt::Display for RemoteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for RemoteError {}

/// One line that `servod-bridge remote` writes to `servoctl --remote`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HelperLine {
    /// The answer to one request line (`control` mode).
    Response(Box<ResponseJson>),
    /// One telemetry sample (`watch` mode), a `servoctl watch --json` record.
    Telemetry(serde_json::Value),
    /// The helper cannot go on; it exits after this line.
    Error(RemoteError),
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{fault, Telemetry};

    fn sample_request() -> ControlRequest {
        let mut r = ControlRequest::new(RequestCode::SetParam);
        r.id = 0x1234_0000_0007;
        r.name = FixedText::new("fusion.h_min");
        r.value = 0.05;
        r.values = [0.1, -0.2, 0.5, 0.0, 0.3, f64::INFINITY];
        r.choice = FixedText::new("mean");
        r.token = FixedText::new("s3cret");
        r
    }

    fn sample_response() -> ControlResponse {
        let mut r = ControlResponse {
            code: ResponseCode::OutOfRange.code(),
            id: 99,
            applied_tick: 12_345,
            message: FixedText::new("fusion.h_min = 7 is outside [0, 1]"),
            ..ControlResponse::default()
        };
        r.status.scheme = FixedText::new("fusion");
        r.status.fault = fault::SENSOR_STALE;
        r.status.ticks = 1 << 40;
        r.status.error_px = f64::NAN;
        r.status.lambda = 0.7;
        r.status.target = [0.0, 0.0, 0.5, 0.0, 0.0, 1.0];
        r.param.name = FixedText::new("fusion.h_min");
        r.param.min = 0.0;
        r.param.max = f64::INFINITY;
        r.param.help = FixedText::new("weight floor (choices: 0=a 1=b)");
        r.param.count = 5;
        r
    }

    #[test]
    fn requests_round_trip_through_json_exactly() {
        let r = sample_request();
        let json = serde_json::to_string(&RequestJson::from_request(&r).expect("to json"))
            .expect("serialize");
        assert!(
            json.contains("\"request\":\"set_param\""),
            "named code: {json}"
        );
        assert!(
            json.contains("\"inf\""),
            "infinity kept as a string: {json}"
        );
        let back: RequestJson = serde_json::from_str(&json).expect("parse");
        assert_eq!(
            back.to_request().expect("to payload"),
            r,
            "lossless round trip"
        );
    }

    #[test]
    fn responses_round_trip_with_nan_and_infinite_values() {
        let r = sample_response();
        let json = serde_json::to_vec(&ResponseJson::from_response(&r).expect("to json"))
            .expect("serialize");
        let back: ResponseJson = serde_json::from_slice(&json).expect("parse");
        let back = back.to_response().expect("to payload");
        assert!(back.status.error_px.is_nan(), "NaN survives");
        assert_eq!(back.param.max, f64::INFINITY, "∞ survives");
        let mut expected = r;
        expected.status.error_px = 0.0;
        let mut got = back;
        got.status.error_px = 0.0;
        assert_eq!(got, expected, "every other field equal");
    }

    #[test]
    fn a_minimal_hand_written_request_is_accepted() {
        let j: RequestJson =
            serde_json::from_str(r#"{"format_version": 2, "request": "switch", "name": "gpm"}"#)
                .expect("optional fields default");
        let r = j.to_request().expect("valid");
        assert_eq!(r.code, RequestCode::Switch.code(), "switch code");
        assert_eq!(r.name.as_str(), Some("gpm"), "name");
    }

    #[test]
    fn unknown_codes_long_names_and_other_versions_are_refused() {
        let mut j = RequestJson::from_request(&sample_request()).expect("json");
        j.request = "reboot".into();
        let e = j.to_request().expect_err("unknown request");
        assert!(
            e.0.contains("known: status, switch"),
            "lists the known ones: {e}"
        );
        let mut j = RequestJson::from_request(&sample_request()).expect("json");
        j.name = "x".repeat(49);
        assert!(
            j.to_request().is_err(),
            "a name beyond FixedText<48> is not truncated"
        );
        let mut j = RequestJson::from_request(&sample_request()).expect("json");
        j.format_version = FORMAT_VERSION + 1;
        let e = j.to_request().expect_err("other version");
        assert!(e.0.contains("same release"), "says how to fix it: {e}");
    }

    fn sample_telemetry() -> Telemetry {
        let mut t = Telemetry {
            seq: 7,
            stamp_ns: 123_456_789,
            tick: 6,
            scheme: FixedText::new("weighted"),
            blend_from: FixedText::new("classic"),
            blend: 0.25,
            error_norm: 0.012,
            error_px: f64::NAN,
            lambda: 1.5,
            task_rank: 6,
            projector_rank: 0,
            active_constraints: 3,
            n_weights: 4,
            alpha: 0.5,
            compute_ns: 4_321,
            tick_ns: 9_876,
            wake_jitter_ns: -12,
            missed_deadlines: 2,
            worst_compute_ns: 50_000,
            n_points: 2,
            fault: fault::PLANT_NOT_READY,
            ..Telemetry::default()
        };
        t.q = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.0];
        t.dq = [1e-3, 0.0, -1e-3, 0.0, 2e-3, 0.0, 0.0];
        t.joint_limit_distance = [0.5, 0.4, 0.3, 0.2, 0.1, 0.0, 0.0];
        t.weights[..4].copy_from_slice(&[0.0, 0.25, 1.0, 0.125]);
        t.points_px[0] = [320.5, 240.25];
        t.points_px[1] = [100.0, 50.0];
        t.desired_px[0] = [300.0, 200.0];
        t.desired_px[1] = [110.0, 60.0];
        t
    }

    #[test]
    fn telemetry_reads_back_from_its_watch_json_record() {
        let t = sample_telemetry();
        let json = telemetry_to_json(&t);
        let back = telemetry_from_json(&json).expect("parse");
        assert!(back.error_px.is_nan(), "an absent value reads as NaN");
        assert!(back.secondary_cost.is_nan(), "NaN default kept");
        let mut a = t;
        let mut b = back;
        for x in [&mut a, &mut b] {
            x.error_px = 0.0;
            x.secondary_cost = 0.0;
        }
        assert_eq!(b, a, "every field read back");
        assert_eq!(
            String::from_utf8(telemetry_to_json(&back)).expect("utf-8"),
            String::from_utf8(json).expect("utf-8"),
            "re-rendering prints the same line"
        );
    }

    #[test]
    fn telemetry_with_more_points_than_the_payload_holds_is_refused() {
        let mut v: serde_json::Value =
            serde_json::from_slice(&telemetry_to_json(&sample_telemetry())).expect("json");
        v["points_px"] = serde_json::json!(vec![
            serde_json::json!({"u": 0.0, "v": 0.0});
            shm_types::MAX_POINTS + 1
        ]);
        v["desired_px"] = v["points_px"].clone();
        let e = telemetry_from_json(v.to_string().as_bytes()).expect_err("too many points");
        assert!(e.0.contains("at most 16"), "names the limit: {e}");
    }

    #[test]
    fn helper_lines_are_tagged_by_kind() {
        let line = serde_json::to_string(&HelperLine::Error(RemoteError {
            message: "no bridge".into(),
        }))
        .expect("json");
        assert_eq!(
            line, r#"{"error":{"message":"no bridge"}}"#,
            "externally tagged"
        );
        let parsed: HelperLine =
            serde_json::from_str(r#"{"telemetry":{"seq":1}}"#).expect("telemetry line");
        assert!(
            matches!(parsed, HelperLine::Telemetry(_)),
            "telemetry variant"
        );
    }
}
