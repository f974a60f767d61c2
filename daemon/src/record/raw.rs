//! Exact bytes of the recorded payloads ("servod-raw" encoding).
//!
//! A recorded message is the in-memory image of its `#[repr(C)]` type, as
//! on the iceoryx2 wire, with every padding byte written as zero (padding is
//! never read, so copying it would copy uninitialised memory). Each type lists
//! its fields once in [`plain_data!`]; the list is checked exhaustive by a
//! destructuring pattern, so a field added to a type and not here is a
//! compile error, and the unit tests check that the listed nested types have
//! no padding of their own.

use shm_types::{
    CameraIntrinsics, ControlRequest, FixedText, ImagePoint, JointState, JointVelocityCommand,
    Occluder, SensorSample,
};
use std::sync::OnceLock;

/// A `#[repr(C)]` type made only of integers and floats (and arrays or
/// padding-free structs of them), so that every bit pattern of its fields
/// is a valid value.
///
/// # Safety
/// Implementors must be `#[repr(C)]`, hold no pointer, bool, enum or other
/// type with invalid bit patterns, and `fields` must list every field —
/// [`plain_data!`] guarantees the last point.
pub unsafe trait PlainData: Copy + 'static {
    /// The type's name in the MCAP schema, e.g. `shm_types::JointState`.
    const TYPE_NAME: &'static str;
    /// Every field, by increasing offset.
    fn fields() -> &'static [Field];
}

/// One field of a [`PlainData`] type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Field {
    pub offset: usize,
    pub size: usize,
    pub name: &'static str,
}

/// The `servod-raw/<version>` message encoding of every raw channel.
pub fn encoding() -> String {
    format!("servod-raw/{}", shm_types::FORMAT_VERSION)
}

/// Writes the exact bytes of `value` into `out` (padding as zeros).
pub fn encode<T: PlainData>(value: &T, out: &mut Vec<u8>) {
    out.clear();
    out.resize(core::mem::size_of::<T>(), 0);
    let base = (value as *const T).cast::<u8>();
    for &Field { offset, size, .. } in T::fields() {
        // SAFETY: [offset, offset + size) is one field of `*value`, a plain
        // integer/float field without padding: initialised bytes.
        let field = unsafe { core::slice::from_raw_parts(base.add(offset), size) };
        out[offset..offset + size].copy_from_slice(field);
    }
}

/// Reads a value back from its exact bytes; `None` when the length differs.
pub fn decode<T: PlainData>(bytes: &[u8]) -> Option<T> {
    if bytes.len() != core::mem::size_of::<T>() {
        return None;
    }
    // SAFETY: the length is right, every bit pattern is a valid `T`
    // (`PlainData`), and `read_unaligned` needs no alignment.
    Some(unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) })
}

/// Bytes of `T` that belong to no field (padding), as (offset, size).
pub fn padding<T: PlainData>() -> Vec<(usize, usize)> {
    let mut gaps = Vec::new();
    let mut end = 0;
    for &Field { offset, size, .. } in T::fields() {
        if offset > end {
            gaps.push((end, offset - end));
        }
        end = end.max(offset + size);
    }
    let total = core::mem::size_of::<T>();
    if total > end {
        gaps.push((end, total - end));
    }
    gaps
}

/// The MCAP schema text of a raw type: its layout, one field a line.
pub fn schema_text<T: PlainData>() -> String {
    let mut s = format!(
        "{} (shm_types FORMAT_VERSION {}): #[repr(C)], {} bytes, native byte order (little-endian here), padding zero\n\
         offset size field\n",
        T::TYPE_NAME,
        shm_types::FORMAT_VERSION,
        core::mem::size_of::<T>()
    );
    for f in T::fields() {
        s += &format!("{:>6} {:>4} {}\n", f.offset, f.size, f.name);
    }
    s
}

fn size_of_pointee<F>(_: *const F) -> usize {
    core::mem::size_of::<F>()
}

/// Implements [`PlainData`] from the exhaustive list of a type's fields.
macro_rules! plain_data {
    ($t:path, $name:literal, { $($f:ident),+ $(,)? }) => {
        // SAFETY: the shm_types payloads are #[repr(C)] plain data (see the
        // crate's rules); the pattern below proves the field list complete.
        unsafe impl PlainData for $t {
            const TYPE_NAME: &'static str = $name;
            fn fields() -> &'static [Field] {
                #[allow(dead_code)]
                fn exhaustive(v: &$t) {
                    let $t { $($f: _),+ } = v;
                }
                static FIELDS: OnceLock<Vec<Field>> = OnceLock::new();
                FIELDS.get_or_init(|| {
                    let probe = core::mem::MaybeUninit::<$t>::uninit();
                    let p = probe.as_ptr();
                    // SAFETY: addr_of! on a field of an uninitialised value
                    // only computes an address; nothing is read.
                    let mut v = vec![$(Field {
                        offset: core::mem::offset_of!($t, $f),
                        size: size_of_pointee(unsafe { core::ptr::addr_of!((*p).$f) }),
                        name: stringify!($f),
                    }),+];
                    v.sort_unstable();
                    v
                })
            }
        }
    };
}

/// What the loop did at one tick, beside its samples and command.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[repr(C)]
pub struct TickStamp {
    /// Controller tick index (the command's `tick`).
    pub tick: u64,
    /// The `now_ns` the tick ran with (staleness in real-time mode).
    pub now_ns: u64,
    /// `seq` of the joint / sensor sample the tick used (0: none).
    pub joint_seq: u64,
    pub sensor_seq: u64,
    /// Bit 0: a joint sample was given; bit 1: a sensor sample was given.
    pub inputs: u32,
    /// Requests applied right before this tick (the request messages
    /// written since the previous tick stamp).
    pub requests: u32,
}

impl TickStamp {
    pub const JOINT: u32 = 1 << 0;
    pub const SENSOR: u32 = 1 << 1;
}

plain_data!(TickStamp, "servod::record::TickStamp", {
    tick, now_ns, joint_seq, sensor_seq, inputs, requests
});
plain_data!(JointState, "shm_types::JointState", {
    format_version, robot, seq, stamp_ns, sim_time_ns, n_joints, plant_state, plant_flags,
    limit_flags, _pad, _pad2, q, dq, q_min, q_max, applied_command_seq
});
plain_data!(SensorSample, "shm_types::SensorSample", {
    format_version, n_points, seq, stamp_ns, joint_seq, camera, points, o_p_points_m, c_t_o_m,
    c_thetau_o_rad, occluder, n_markers, frame_period_ns, fixed_camera, f_m_fc, e_p_markers_m, markers
});
plain_data!(JointVelocityCommand, "shm_types::JointVelocityCommand", {
    format_version, fault, seq, stamp_ns, tick, dq, joint_seq, joint_stamp_ns, sensor_seq,
    sensor_stamp_ns
});
plain_data!(ControlRequest, "shm_types::ControlRequest", {
    format_version, code, id, name, _pad0, value, index, _pad, values, choice, token
});
// Nested types: listed so the tests can check they have no padding.
plain_data!(ImagePoint, "shm_types::ImagePoint", { x, y, u_px, v_px, z_m, visible, _pad });
plain_data!(CameraIntrinsics, "shm_types::CameraIntrinsics", {
    px, py, u0, v0, width_px, height_px
});
plain_data!(Occluder, "shm_types::Occluder", { present, visible, centre, radius_m });
plain_data!(FixedText::<32>, "shm_types::FixedText<32>", { len, bytes });
plain_data!(FixedText::<48>, "shm_types::FixedText<48>", { len, bytes });
plain_data!(FixedText::<64>, "shm_types::FixedText<64>", { len, bytes });

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_field_types_have_no_padding_so_field_bytes_are_initialised() {
        for (name, gaps) in [
            (ImagePoint::TYPE_NAME, padding::<ImagePoint>()),
            (CameraIntrinsics::TYPE_NAME, padding::<CameraIntrinsics>()),
            (Occluder::TYPE_NAME, padding::<Occluder>()),
            (<FixedText<32>>::TYPE_NAME, padding::<FixedText<32>>()),
            (<FixedText<48>>::TYPE_NAME, padding::<FixedText<48>>()),
            (<FixedText<64>>::TYPE_NAME, padding::<FixedText<64>>()),
            (TickStamp::TYPE_NAME, padding::<TickStamp>()),
        ] {
            assert!(gaps.is_empty(), "{name} has padding {gaps:?}");
        }
    }

    #[test]
    fn top_level_gaps_are_alignment_padding_only() {
        for (name, gaps) in [
            (JointState::TYPE_NAME, padding::<JointState>()),
            (SensorSample::TYPE_NAME, padding::<SensorSample>()),
            (
                JointVelocityCommand::TYPE_NAME,
                padding::<JointVelocityCommand>(),
            ),
            (ControlRequest::TYPE_NAME, padding::<ControlRequest>()),
        ] {
            assert!(
                gaps.iter().all(|&(_, size)| size < 8),
                "{name}: a gap of 8 bytes or more is a field missing from the list: {gaps:?}"
            );
        }
    }

    #[test]
    fn a_sample_round_trips_through_its_exact_bytes_with_zeroed_padding() {
        let mut j = JointState {
            seq: 42,
            q: [0.1, -0.2, 1.0 / 3.0, f64::MIN_POSITIVE, -0.0, 7.0, 0.0],
            ..JointState::default()
        };
        j.limit_flags[3] = 1;
        let mut bytes = Vec::new();
        encode(&j, &mut bytes);
        assert_eq!(bytes.len(), core::mem::size_of::<JointState>(), "size");
        for (offset, size) in padding::<JointState>() {
            assert!(
                bytes[offset..offset + size].iter().all(|b| *b == 0),
                "padding at {offset} must be zero"
            );
        }
        let back: JointState = decode(&bytes).expect("decodes");
        let bits = |v: &[f64; shm_types::MAX_JOINTS]| v.map(f64::to_bits);
        assert_eq!(bits(&back.q), bits(&j.q), "q round-trips bit for bit");
        assert_eq!(back, j, "every field round-trips");
        assert!(
            decode::<JointState>(&bytes[1..]).is_none(),
            "a wrong length is refused"
        );
    }
}
