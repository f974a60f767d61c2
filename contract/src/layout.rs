//! The layout of every wire payload, read from the compiled `shm_types`
//! (`size_of`, `align_of`, `offset_of!`, the iceoryx2 type names), with the
//! constants, codes and flag bits a plant or client in another language needs.
//!
//! Each payload is listed with all of its fields through [`payload!`], which
//! also destructures the struct without `..`: a field added to `shm_types`
//! and not listed here is a compile error, so the description cannot go stale.

use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;
use shm_types::services::qos;
use shm_types::*;

/// One field of a payload.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Field {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
    /// The Rust type as `core::any::type_name` spells it, e.g. `[f64; 6]`.
    pub rust_type: &'static str,
}

/// One `#[repr(C)]` struct of `shm_types`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Payload {
    /// Rust name, generics included (`FixedText<48>`).
    pub rust_name: String,
    /// Name in the C header and the Python module (`FixedText_48`).
    pub c_name: String,
    /// The iceoryx2 type name (`#[type_name]`), which both ends of a service must agree on.
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: Vec<Field>,
}

/// A named integer value (constant, code or flag bit).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Named {
    pub name: String,
    pub value: u64,
}

/// The values of one wire code (`PlantState`, `RobotCode`…) or flag set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CodeSet {
    pub name: &'static str,
    /// The field(s) that carry it.
    pub carried_in: &'static str,
    /// "code" (one value) or "bits" (a set of flags).
    pub kind: &'static str,
    pub values: Vec<Named>,
}

/// One iceoryx2 service of a namespace (`<namespace>/<topic>`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Service {
    pub topic: &'static str,
    /// "publish-subscribe", "request-response" or "event".
    pub pattern: &'static str,
    /// Payload type(s): one for publish-subscribe, request and response for
    /// request-response, none for events.
    pub payloads: Vec<&'static str>,
    pub from: &'static str,
    pub to: &'static str,
    pub rate: &'static str,
}

/// Everything the contract's generated files are made from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Layout {
    pub format_version: u32,
    pub endianness: &'static str,
    pub constants: Vec<Named>,
    /// Service settings every process requests (`shm_types::services::qos`);
    /// a process that creates a service with other values locks the others out.
    pub qos: Vec<Named>,
    pub codes: Vec<CodeSet>,
    pub services: Vec<Service>,
    /// Nested structs first, so that each is defined before it is used.
    pub payloads: Vec<Payload>,
}

fn size_of_field<T, F>(_: fn(&T) -> &F) -> usize {
    core::mem::size_of::<F>()
}

fn type_of_field<T, F>(_: fn(&T) -> &F) -> &'static str {
    core::any::type_name::<F>()
}

/// Describes a struct from the exhaustive list of its fields.
macro_rules! payload {
    ($t:ty, $c_name:expr, $pat:ident { $($field:ident),+ $(,)? }) => {{
        #[allow(dead_code)]
        fn exhaustive(v: $t) {
            let $pat { $($field: _),+ } = v;
        }
        Payload {
            rust_name: short_name(core::any::type_name::<$t>()),
            c_name: $c_name.to_string(),
            // SAFETY: reads the name `#[type_name]` gave the type.
            type_name: unsafe { <$t as ZeroCopySend>::type_name() },
            size: core::mem::size_of::<$t>(),
            align: core::mem::align_of::<$t>(),
            fields: vec![$(Field {
                name: stringify!($field),
                offset: core::mem::offset_of!($t, $field),
                size: size_of_field(|v: &$t| &v.$field),
                rust_type: short_type(type_of_field(|v: &$t| &v.$field)),
            }),+],
        }
    }};
}

/// `shm_types::text::FixedText<48>` → `FixedText<48>`.
fn short_name(full: &str) -> String {
    let (path, generics) = full.split_once('<').unwrap_or((full, ""));
    let base = path.rsplit("::").next().unwrap_or(path);
    if generics.is_empty() {
        base.to_string()
    } else {
        format!("{base}<{generics}")
    }
}

/// Strips module paths from a field type: `[shm_types::sensor::ImagePoint; 16]`
/// → `[ImagePoint; 16]` (leaked once per field: the description lives for the run).
fn short_type(full: &'static str) -> &'static str {
    let mut out = String::new();
    for (i, part) in full.split("::").enumerate() {
        if i == 0 {
            out.push_str(part);
            continue;
        }
        // Drop the path segment just written (up to the last delimiter).
        let cut = out.rfind(['[', '<', ' ', ';', ',']).map_or(0, |p| p + 1);
        out.truncate(cut);
        out.push_str(part);
    }
    Box::leak(out.into_boxed_str())
}

fn named(name: impl Into<String>, value: u64) -> Named {
    Named {
        name: name.into(),
        value,
    }
}

/// `ViperS850` → `VIPER_S850`; `sensor-stale` → `SENSOR_STALE`.
pub fn upper_snake(s: &str) -> String {
    let mut out = String::new();
    let mut prev_lower = false;
    for c in s.chars() {
        if c == '-' || c == '_' {
            out.push('_');
            prev_lower = false;
        } else if c.is_ascii_uppercase() {
            if prev_lower {
                out.push('_');
            }
            out.push(c);
            prev_lower = false;
        } else {
            out.push(c.to_ascii_uppercase());
            prev_lower = c.is_ascii_lowercase() || c.is_ascii_digit();
        }
    }
    out
}

fn code_set<T: Copy + core::fmt::Debug>(
    name: &'static str,
    carried_in: &'static str,
    all: &[T],
    code: fn(T) -> u32,
) -> CodeSet {
    CodeSet {
        name,
        carried_in,
        kind: "code",
        values: all
            .iter()
            .map(|v| named(upper_snake(&format!("{v:?}")), u64::from(code(*v))))
            .collect(),
    }
}

fn bit_set(name: &'static str, carried_in: &'static str, bits: &[(u64, &str)]) -> CodeSet {
    CodeSet {
        name,
        carried_in,
        kind: "bits",
        values: bits
            .iter()
            .map(|(b, n)| named(upper_snake(n), *b))
            .collect(),
    }
}

fn codes() -> Vec<CodeSet> {
    let faults: Vec<(u64, &str)> = fault::NAMES
        .iter()
        .map(|(b, n)| (u64::from(*b), *n))
        .collect();
    vec![
        code_set(
            "PlantState",
            "JointState.plant_state",
            PlantState::ALL,
            PlantState::code,
        ),
        code_set(
            "RobotCode",
            "JointState.robot",
            RobotCode::ALL,
            RobotCode::code,
        ),
        code_set(
            "RequestCode",
            "ControlRequest.code",
            RequestCode::ALL,
            RequestCode::code,
        ),
        code_set(
            "ResponseCode",
            "ControlResponse.code, PlantResponse.code",
            ResponseCode::ALL,
            ResponseCode::code,
        ),
        code_set(
            "PlantRequestCode",
            "PlantRequest.code",
            PlantRequestCode::ALL,
            PlantRequestCode::code,
        ),
        code_set(
            "PlantFault",
            "PlantRequest.fault",
            PlantFault::ALL,
            PlantFault::code,
        ),
        code_set(
            "ImageEncoding",
            "ImageHeader.encoding",
            ImageEncoding::ALL,
            ImageEncoding::code,
        ),
        bit_set(
            "fault",
            "JointVelocityCommand.fault, Telemetry.fault, StatusSnapshot.fault",
            &faults,
        ),
        bit_set(
            "plant_flag",
            "JointState.plant_flags",
            &[
                (u64::from(plant_flag::WATCHDOG), "watchdog"),
                (u64::from(plant_flag::LOCKSTEP), "lockstep"),
                (u64::from(plant_flag::LIMIT_HIT), "limit-hit"),
                (u64::from(plant_flag::ROBOT_FAULT), "robot-fault"),
            ],
        ),
        bit_set(
            "limit",
            "JointState.limit_flags[i]",
            &[
                (u64::from(limit::AT_LOWER), "at-lower"),
                (u64::from(limit::AT_UPPER), "at-upper"),
                (u64::from(limit::SATURATED), "saturated"),
            ],
        ),
    ]
}

fn services() -> Vec<Service> {
    let s = |topic, pattern, payloads: &[&'static str], from, to, rate| Service {
        topic,
        pattern,
        payloads: payloads.to_vec(),
        from,
        to,
        rate,
    };
    let pubsub = "publish-subscribe";
    vec![
        s(
            "joint_state",
            pubsub,
            &["JointState"],
            "plant",
            "servod, watchers",
            "every plant cycle (1 kHz)",
        ),
        s(
            "sensor",
            pubsub,
            &["SensorSample"],
            "plant",
            "servod, watchers",
            "every plant cycle, or at the camera rate",
        ),
        s(
            "sample_event",
            "event",
            &[],
            "plant",
            "servod (lockstep, cycle-locked loop)",
            "after each joint_state + sensor pair",
        ),
        s(
            "joint_velocity",
            pubsub,
            &["JointVelocityCommand"],
            "servod",
            "plant",
            "every daemon tick (1 kHz)",
        ),
        s(
            "command_event",
            "event",
            &[],
            "servod",
            "plant",
            "after each command",
        ),
        s(
            "telemetry",
            pubsub,
            &["Telemetry"],
            "servod",
            "servoctl, bridge, recorders",
            "every daemon tick",
        ),
        s(
            "control",
            "request-response",
            &["ControlRequest", "ControlResponse"],
            "servoctl, scripts",
            "servod",
            "on demand",
        ),
        s(
            "plant_control",
            "request-response",
            &["PlantRequest", "PlantResponse"],
            "servoctl, tests, servod",
            "plant",
            "on demand",
        ),
        s(
            "image",
            pubsub,
            &["ImageFrame"],
            "plant or camera driver",
            "servod-vision, bridge, recorders",
            "at the camera rate (30 Hz by default)",
        ),
    ]
}

fn payloads() -> Vec<Payload> {
    vec![
        payload!(FixedText<16>, "FixedText_16", FixedText { len, bytes }),
        payload!(FixedText<32>, "FixedText_32", FixedText { len, bytes }),
        payload!(FixedText<48>, "FixedText_48", FixedText { len, bytes }),
        payload!(FixedText<64>, "FixedText_64", FixedText { len, bytes }),
        payload!(FixedText<160>, "FixedText_160", FixedText { len, bytes }),
        payload!(FixedText<240>, "FixedText_240", FixedText { len, bytes }),
        payload!(
            ImagePoint,
            "ImagePoint",
            ImagePoint {
                x,
                y,
                u_px,
                v_px,
                z_m,
                visible,
                _pad
            }
        ),
        payload!(
            CameraIntrinsics,
            "CameraIntrinsics",
            CameraIntrinsics {
                px,
                py,
                u0,
                v0,
                width_px,
                height_px
            }
        ),
        payload!(
            Occluder,
            "Occluder",
            Occluder {
                present,
                visible,
                centre,
                radius_m
            }
        ),
        payload!(
            JointState,
            "JointState",
            JointState {
                format_version,
                robot,
                seq,
                stamp_ns,
                sim_time_ns,
                n_joints,
                plant_state,
                plant_flags,
                limit_flags,
                _pad,
                _pad2,
                q,
                dq,
                q_min,
                q_max,
                applied_command_seq,
            }
        ),
        payload!(
            SensorSample,
            "SensorSample",
            SensorSample {
                format_version,
                n_points,
                seq,
                stamp_ns,
                joint_seq,
                camera,
                points,
                o_p_points_m,
                c_t_o_m,
                c_thetau_o_rad,
                occluder,
                n_markers,
                frame_period_ns,
                fixed_camera,
                f_m_fc,
                e_p_markers_m,
                markers,
            }
        ),
        payload!(
            ImageHeader,
            "ImageHeader",
            ImageHeader {
                format_version,
                encoding,
                width_px,
                height_px,
                stride_bytes,
                _pad,
                data_len,
                seq,
                exposure_stamp_ns,
                stamp_ns,
                joint_seq,
                camera,
            }
        ),
        payload!(ImageFrame, "ImageFrame", ImageFrame { header, data }),
        payload!(
            JointVelocityCommand,
            "JointVelocityCommand",
            JointVelocityCommand {
                format_version,
                fault,
                seq,
                stamp_ns,
                tick,
                dq,
                joint_seq,
                joint_stamp_ns,
                sensor_seq,
                sensor_stamp_ns,
            }
        ),
        payload!(
            Telemetry,
            "Telemetry",
            Telemetry {
                format_version,
                fault,
                seq,
                stamp_ns,
                tick,
                scheme,
                blend_from,
                blend,
                error_norm,
                error_px,
                dq,
                q,
                joint_limit_distance,
                lambda,
                secondary_cost,
                task_rank,
                projector_rank,
                active_constraints,
                n_weights,
                weights,
                alpha,
                compute_ns,
                tick_ns,
                wake_jitter_ns,
                missed_deadlines,
                worst_compute_ns,
                n_points,
                shaped,
                points_px,
                desired_px,
                timing_mode,
                tick_cause,
                joint_seq,
                sample_stamp_ns,
                sample_read_ns,
                command_published_ns,
                phase_ns,
            }
        ),
        payload!(
            ControlRequest,
            "ControlRequest",
            ControlRequest {
                format_version,
                code,
                id,
                name,
                _pad0,
                value,
                index,
                _pad,
                values,
                choice,
                token,
            }
        ),
        payload!(
            StatusSnapshot,
            "StatusSnapshot",
            StatusSnapshot {
                scheme,
                fault,
                lockstep,
                _pad0,
                ticks,
                missed_deadlines,
                worst_compute_ns,
                rejected_samples,
                fault_ticks,
                lambda,
                error_norm,
                error_px,
                period_ns,
                uptime_ns,
                pid,
                rt_granted,
                rt_requested,
                _pad,
                target,
                timing_mode,
                _pad2,
                phase_ns,
                sample_ticks,
                deadline_ticks,
            }
        ),
        payload!(
            ParamInfo,
            "ParamInfo",
            ParamInfo {
                name,
                unit,
                help,
                _pad,
                value,
                default_value,
                min,
                max,
                index,
                count
            }
        ),
        payload!(
            ControlResponse,
            "ControlResponse",
            ControlResponse {
                format_version,
                code,
                id,
                applied_tick,
                message,
                _pad,
                status,
                param
            }
        ),
        payload!(
            PlantRequest,
            "PlantRequest",
            PlantRequest {
                format_version,
                code,
                id,
                q,
                fault,
                _pad,
                duration_s
            }
        ),
        payload!(
            PlantResponse,
            "PlantResponse",
            PlantResponse {
                format_version,
                code,
                id,
                message,
                _pad,
                joint_state
            }
        ),
    ]
}

impl Layout {
    /// The payloads that travel on a service (not only nested in another).
    pub fn service_payloads(&self) -> impl Iterator<Item = &Payload> {
        self.payloads.iter().filter(|p| {
            self.services
                .iter()
                .any(|s| s.payloads.contains(&p.rust_name.as_str()))
        })
    }

    /// The payload of a Rust name (`FixedText<48>`, `JointState`).
    pub fn payload(&self, rust_name: &str) -> Option<&Payload> {
        self.payloads.iter().find(|p| p.rust_name == rust_name)
    }
}

/// The contract as compiled into this build of `shm_types`.
pub fn layout() -> Layout {
    Layout {
        format_version: FORMAT_VERSION,
        endianness: if cfg!(target_endian = "little") {
            "little"
        } else {
            "big"
        },
        constants: vec![
            named("FORMAT_VERSION", u64::from(FORMAT_VERSION)),
            named("MAX_JOINTS", MAX_JOINTS as u64),
            named("MAX_POINTS", MAX_POINTS as u64),
            named("MAX_MARKERS", MAX_MARKERS as u64),
            named("MAX_WEIGHTS", MAX_WEIGHTS as u64),
            named("LIMIT_FLAGS_PAD", LIMIT_FLAGS_PAD as u64),
            named("MAX_STAMP_AHEAD_NS", MAX_STAMP_AHEAD_NS),
            named("MAX_FRAME_PERIOD_NS", u64::from(MAX_FRAME_PERIOD_NS)),
            named("MAX_IMAGE_WIDTH", MAX_IMAGE_WIDTH as u64),
            named("MAX_IMAGE_HEIGHT", MAX_IMAGE_HEIGHT as u64),
            named("MAX_IMAGE_BYTES", MAX_IMAGE_BYTES as u64),
        ],
        qos: vec![
            named("HISTORY", qos::HISTORY as u64),
            named("STREAM_BUFFER", qos::STREAM_BUFFER as u64),
            named("TELEMETRY_BUFFER", qos::TELEMETRY_BUFFER as u64),
            named("MAX_PUBLISHERS", qos::MAX_PUBLISHERS as u64),
            named("MAX_SUBSCRIBERS", qos::MAX_SUBSCRIBERS as u64),
            named("MAX_NODES", qos::MAX_NODES as u64),
            named("MAX_CLIENTS", qos::MAX_CLIENTS as u64),
            named("MAX_SERVERS", qos::MAX_SERVERS as u64),
            named("IMAGE_HISTORY", qos::IMAGE_HISTORY as u64),
            named("IMAGE_BUFFER", qos::IMAGE_BUFFER as u64),
            named("IMAGE_MAX_SUBSCRIBERS", qos::IMAGE_MAX_SUBSCRIBERS as u64),
        ],
        codes: codes(),
        services: services(),
        payloads: payloads(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_lose_their_module_paths() {
        assert_eq!(
            short_name("shm_types::text::FixedText<48>"),
            "FixedText<48>"
        );
        assert_eq!(
            short_type("[shm_types::sensor::ImagePoint; 16]"),
            "[ImagePoint; 16]"
        );
        assert_eq!(short_type("[[f64; 3]; 16]"), "[[f64; 3]; 16]");
        assert_eq!(upper_snake("ViperS850"), "VIPER_S850");
        assert_eq!(upper_snake("sensor-stale"), "SENSOR_STALE");
    }

    #[test]
    fn fields_tile_each_payload_without_a_gap_so_every_padding_byte_is_a_field() {
        for p in layout().payloads {
            let mut end = 0;
            for f in &p.fields {
                assert_eq!(
                    f.offset, end,
                    "{}.{} does not start where the field before it ends: \
                     implicit padding (add a `_pad` field) or an overlap",
                    p.rust_name, f.name
                );
                end = f.offset + f.size;
            }
            assert_eq!(
                end, p.size,
                "{} has implicit padding at its end (add a `_pad` field)",
                p.rust_name
            );
        }
    }
}
