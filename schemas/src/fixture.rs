//! Samples for tests of the JSON forms (this crate's and the bridge's):
//! a telemetry record with two image points, the plant's joint sample of
//! a Viper s850 within ±2 rad limits, and a camera sample of a two-point
//! target 0.5 m ahead with an occluder. Enabled by the `fixtures` feature
//! (a dev-dependency feature; not for production code).

use crate::topics::JointLimits;
use shm_types::{FixedText, JointState, RobotCode, SensorSample, Telemetry, MAX_JOINTS};

/// Loop stamp of [`telemetry`], ns.
pub const STAMP_NS: u64 = 1_000_000;

/// Tick 42 of `fusion`: two current and desired points, three weights,
/// q = (0, 1, −1, 0…), no RMS error (NaN).
pub fn telemetry() -> Telemetry {
    let mut t = Telemetry {
        tick: 42,
        stamp_ns: STAMP_NS,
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
    t.q[1] = 1.0;
    t.q[2] = -1.0;
    t
}

/// ±2 rad on every joint.
pub fn limits() -> JointLimits {
    JointLimits {
        n_joints: MAX_JOINTS,
        q_min: [-2.0; MAX_JOINTS],
        q_max: [2.0; MAX_JOINTS],
    }
}

/// The joint sample of a Viper s850 (6 joints) within ±2 rad.
pub fn joint_state() -> JointState {
    JointState {
        robot: RobotCode::ViperS850.code(),
        n_joints: 6,
        q_min: [-2.0; MAX_JOINTS],
        q_max: [2.0; MAX_JOINTS],
        ..JointState::default()
    }
}

/// Two target points (the first seen), 800 px focal length on a 640 × 480
/// image, the target 0.5 m ahead and slightly turned, an occluder at 0.3 m.
pub fn sensor() -> SensorSample {
    let mut s = SensorSample {
        n_points: 2,
        c_t_o_m: [0.01, -0.02, 0.5],
        c_thetau_o_rad: [0.1, 0.0, -0.2],
        ..SensorSample::default()
    };
    s.camera.px = 800.0;
    s.camera.py = 800.0;
    s.camera.u0 = 320.0;
    s.camera.v0 = 240.0;
    s.camera.width_px = 640.0;
    s.camera.height_px = 480.0;
    s.o_p_points_m[0] = [0.05, 0.05, 0.0];
    s.o_p_points_m[1] = [-0.05, 0.05, 0.0];
    s.points[0].visible = 1;
    s.occluder.present = 1;
    s.occluder.centre.z_m = 0.3;
    s.occluder.radius_m = 0.02;
    s
}
