//! The payloads of the exchange as bytes, for the Unix-domain-socket side
//! (iceoryx2 moves the typed values itself): a sample message is a
//! `JointState` followed by a `SensorSample`, a reply is a
//! `JointVelocityCommand` — the very types servod exchanges.
//!
//! `SensorSample` and `JointVelocityCommand` have no implicit padding (their
//! sizes equal the sum of their fields', checked by the tests), so their
//! bytes are all initialised and are copied as they are. `JointState` has a
//! 4-byte hole before `q`, so it is written field by field into a zeroed
//! buffer instead. Every type here is plain numbers, so any byte pattern
//! read back is a valid value.

use core::mem::{offset_of, size_of};
use shm_types::{JointState, JointVelocityCommand, SensorSample};

/// Bytes of a `JointState` on the socket.
pub const JOINT_BYTES: usize = size_of::<JointState>();
/// Bytes of a `SensorSample` on the socket.
pub const SENSOR_BYTES: usize = size_of::<SensorSample>();
/// Bytes of a sample message (joint state, then sensor sample).
pub const SAMPLE_BYTES: usize = JOINT_BYTES + SENSOR_BYTES;
/// Bytes of a reply (`JointVelocityCommand`).
pub const COMMAND_BYTES: usize = size_of::<JointVelocityCommand>();

fn put(buf: &mut [u8], offset: usize, bytes: &[u8]) {
    buf[offset..offset + bytes.len()].copy_from_slice(bytes);
}

fn put_f64s(buf: &mut [u8], offset: usize, values: &[f64]) {
    for (i, v) in values.iter().enumerate() {
        put(buf, offset + 8 * i, &v.to_ne_bytes());
    }
}

/// Writes `j` field by field into `buf` (`JOINT_BYTES`); the hole stays zero.
pub fn encode_joint(j: &JointState, buf: &mut [u8]) {
    buf[..JOINT_BYTES].fill(0);
    put(
        buf,
        offset_of!(JointState, format_version),
        &j.format_version.to_ne_bytes(),
    );
    put(buf, offset_of!(JointState, robot), &j.robot.to_ne_bytes());
    put(buf, offset_of!(JointState, seq), &j.seq.to_ne_bytes());
    put(
        buf,
        offset_of!(JointState, stamp_ns),
        &j.stamp_ns.to_ne_bytes(),
    );
    put(
        buf,
        offset_of!(JointState, sim_time_ns),
        &j.sim_time_ns.to_ne_bytes(),
    );
    put(
        buf,
        offset_of!(JointState, n_joints),
        &j.n_joints.to_ne_bytes(),
    );
    put(
        buf,
        offset_of!(JointState, plant_state),
        &j.plant_state.to_ne_bytes(),
    );
    put(
        buf,
        offset_of!(JointState, plant_flags),
        &j.plant_flags.to_ne_bytes(),
    );
    put(buf, offset_of!(JointState, limit_flags), &j.limit_flags);
    put(buf, offset_of!(JointState, _pad), &j._pad);
    put_f64s(buf, offset_of!(JointState, q), &j.q);
    put_f64s(buf, offset_of!(JointState, dq), &j.dq);
    put_f64s(buf, offset_of!(JointState, q_min), &j.q_min);
    put_f64s(buf, offset_of!(JointState, q_max), &j.q_max);
    put(
        buf,
        offset_of!(JointState, applied_command_seq),
        &j.applied_command_seq.to_ne_bytes(),
    );
}

/// Reads a plain-number value from the start of `buf`.
///
/// # Safety
/// `T` must be made of integers and floats only (every bit pattern valid),
/// and `buf` must hold at least `size_of::<T>()` initialised bytes.
unsafe fn read<T: Copy>(buf: &[u8]) -> T {
    debug_assert!(buf.len() >= size_of::<T>());
    // SAFETY: the caller guarantees the length and that any bytes make a T;
    // read_unaligned has no alignment requirement.
    unsafe { core::ptr::read_unaligned(buf.as_ptr().cast::<T>()) }
}

/// The bytes of a value without implicit padding.
///
/// # Safety
/// `T` must have no implicit padding (every byte initialised).
unsafe fn bytes_of<T: Copy>(v: &T) -> &[u8] {
    // SAFETY: `v` is a valid reference to size_of::<T>() bytes, all
    // initialised per the caller's guarantee.
    unsafe { core::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }
}

/// A sample message: the joint state, then the sensor sample.
pub fn encode_sample(j: &JointState, s: &SensorSample, buf: &mut [u8; SAMPLE_BYTES]) {
    encode_joint(j, &mut buf[..JOINT_BYTES]);
    // SAFETY: SensorSample has no implicit padding (test `payloads_have_no_hidden_padding`).
    buf[JOINT_BYTES..].copy_from_slice(unsafe { bytes_of(s) });
}

pub fn decode_sample(buf: &[u8; SAMPLE_BYTES]) -> (JointState, SensorSample) {
    // SAFETY: both types are plain numbers; the buffer holds SAMPLE_BYTES initialised bytes.
    unsafe { (read(&buf[..JOINT_BYTES]), read(&buf[JOINT_BYTES..])) }
}

pub fn encode_command(c: &JointVelocityCommand, buf: &mut [u8; COMMAND_BYTES]) {
    // SAFETY: JointVelocityCommand has no implicit padding (test below).
    buf.copy_from_slice(unsafe { bytes_of(c) });
}

pub fn decode_command(buf: &[u8; COMMAND_BYTES]) -> JointVelocityCommand {
    // SAFETY: plain numbers; COMMAND_BYTES initialised bytes.
    unsafe { read(buf) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{CameraIntrinsics, ImagePoint, Occluder, MAX_MARKERS, MAX_POINTS};

    #[test]
    fn payloads_have_no_hidden_padding() {
        let point = 5 * 8 + 2 * 4;
        assert_eq!(size_of::<ImagePoint>(), point, "ImagePoint");
        assert_eq!(size_of::<CameraIntrinsics>(), 6 * 8, "CameraIntrinsics");
        assert_eq!(size_of::<Occluder>(), 2 * 4 + point + 8, "Occluder");
        let sensor = 4 + 4 + 3 * 8 // format_version, n_points, seq, stamp, joint_seq
            + 48                      // camera
            + MAX_POINTS * point      // points
            + MAX_POINTS * 24         // o_p_points_m
            + 24 + 24                 // c_t_o_m, c_thetau_o_rad
            + size_of::<Occluder>()
            + 4 + 4                   // n_markers, frame_period_ns
            + 48                      // fixed_camera
            + 12 * 8                  // f_m_fc
            + MAX_MARKERS * 24        // e_p_markers_m
            + MAX_MARKERS * point; // markers
        assert_eq!(
            size_of::<SensorSample>(),
            sensor,
            "SensorSample fields fill it"
        );
        let command = 4 + 4 + 3 * 8 + shm_types::MAX_JOINTS * 8 + 4 * 8;
        assert_eq!(
            size_of::<JointVelocityCommand>(),
            command,
            "JointVelocityCommand fields fill it"
        );
    }

    #[test]
    fn a_sample_and_a_command_read_back_as_they_were_written() {
        let j = JointState {
            seq: 42,
            stamp_ns: 123_456_789,
            q: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.0],
            limit_flags: [1, 0, 2, 0, 0, 3, 0],
            applied_command_seq: 41,
            ..JointState::default()
        };
        let mut s = SensorSample {
            seq: 42,
            joint_seq: 42,
            n_points: 4,
            ..SensorSample::default()
        };
        s.points[3].u_px = 321.5;
        let mut buf = [0u8; SAMPLE_BYTES];
        encode_sample(&j, &s, &mut buf);
        let (j2, s2) = decode_sample(&buf);
        assert_eq!(j2, j, "joint state round trip");
        assert_eq!(s2, s, "sensor sample round trip");
        let c = JointVelocityCommand {
            seq: 7,
            joint_seq: 42,
            joint_stamp_ns: 123_456_789,
            dq: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.0],
            ..JointVelocityCommand::default()
        };
        let mut cb = [0u8; COMMAND_BYTES];
        encode_command(&c, &mut cb);
        assert_eq!(decode_command(&cb), c, "command round trip");
    }
}
