//! The `SensorSample` of one frame: the 4 tag corners as servod's square
//! target (the order of `sim_plant::scene::target_points` for the square
//! layout, the model `o_p_points_m` = the tag corners at ±size/2 in the
//! target plane), stamped at the frame's exposure, with the frame's
//! `joint_seq`. A frame without the tag gives `n_points = 0`: servod then
//! faults `not-enough-points` and commands zero velocity.

use crate::detect::TagSighting;
use nalgebra::Point3;
use shm_types::{CameraIntrinsics, ImagePoint, SensorSample};

/// The tag corners in the target frame, servod's square-target order.
pub fn tag_model_m(tag_size_m: f64) -> [[f64; 3]; 4] {
    let h = tag_size_m / 2.0;
    [[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]
}

/// Stamps of the frame a sample comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameStamps {
    /// Sample seq (vision's own counter, from 1).
    pub seq: u64,
    /// Mid-exposure, CLOCK_MONOTONIC ns.
    pub exposure_ns: u64,
    /// `JointState` seq at exposure (0 = unknown).
    pub joint_seq: u64,
    /// The camera's frame period, ns (0 = unknown): servod then holds the
    /// sample for its `--stale-frames` periods.
    pub frame_period_ns: u32,
}

/// Fills the sample of a frame; `sighting` None = the tag was not seen.
pub fn sensor_sample(
    sighting: Option<&TagSighting>,
    camera: &CameraIntrinsics,
    tag_size_m: f64,
    stamps: FrameStamps,
) -> SensorSample {
    let mut s = SensorSample {
        seq: stamps.seq,
        stamp_ns: stamps.exposure_ns,
        joint_seq: stamps.joint_seq,
        frame_period_ns: stamps.frame_period_ns,
        camera: *camera,
        ..SensorSample::default()
    };
    let Some(t) = sighting else {
        return s;
    };
    let model = tag_model_m(tag_size_m);
    // Depth from the pose; without a pose no point can be used (Z unknown).
    let Some(c_m_o) = t.c_m_o else {
        return s;
    };
    s.n_points = 4;
    for (i, (&[u, v], o_p)) in t.corners_px.iter().zip(&model).enumerate() {
        let z = (c_m_o * Point3::from(*o_p)).z;
        let inside = (-0.5..camera.width_px - 0.5).contains(&u)
            && (-0.5..camera.height_px - 0.5).contains(&v);
        s.points[i] = ImagePoint {
            x: (u - camera.u0) / camera.px,
            y: (v - camera.v0) / camera.py,
            u_px: u,
            v_px: v,
            z_m: z,
            visible: u32::from(z > 0.0 && inside),
            _pad: 0,
        };
        s.o_p_points_m[i] = *o_p;
    }
    let tr = c_m_o.translation.vector;
    let tu = c_m_o.rotation.scaled_axis();
    s.c_t_o_m = [tr.x, tr.y, tr.z];
    s.c_thetau_o_rad = [tu.x, tu.y, tu.z];
    if s.validate().is_err() {
        // Never publish what servod would refuse: report the tag as lost.
        s.n_points = 0;
        s.points = [ImagePoint::default(); shm_types::MAX_POINTS];
        s.o_p_points_m = [[0.0; 3]; shm_types::MAX_POINTS];
        s.c_t_o_m = [0.0; 3];
        s.c_thetau_o_rad = [0.0; 3];
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn cam() -> CameraIntrinsics {
        CameraIntrinsics {
            px: 600.0,
            py: 600.0,
            u0: 320.0,
            v0: 240.0,
            width_px: 640.0,
            height_px: 480.0,
        }
    }

    #[test]
    fn a_lost_tag_gives_no_points_and_keeps_the_stamps() {
        let stamps = FrameStamps {
            seq: 3,
            exposure_ns: 1_000,
            joint_seq: 7,
            frame_period_ns: 33_333_333,
        };
        let s = sensor_sample(None, &cam(), 0.1, stamps);
        assert_eq!(s.n_points, 0);
        assert_eq!((s.seq, s.stamp_ns, s.joint_seq), (3, 1_000, 7));
        assert_eq!(s.frame_period_ns, 33_333_333, "the period is stated");
        assert!(s.validate().is_ok());
    }

    #[test]
    fn corners_become_normalised_points_with_depth_from_the_pose() {
        let pose =
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.5), UnitQuaternion::identity());
        let sighting = TagSighting {
            id: 0,
            hamming: 0,
            decision_margin: 100.0,
            corners_px: [
                [260.0, 180.0],
                [380.0, 180.0],
                [380.0, 300.0],
                [260.0, 300.0],
            ],
            c_m_o: Some(pose),
        };
        let s = sensor_sample(Some(&sighting), &cam(), 0.1, FrameStamps::default());
        assert_eq!(s.n_points, 4);
        assert!((s.points[0].x + 0.1).abs() < 1e-12 && (s.points[0].y + 0.1).abs() < 1e-12);
        assert!(s
            .points
            .iter()
            .take(4)
            .all(|p| (p.z_m - 0.5).abs() < 1e-12 && p.visible == 1));
        assert_eq!(s.o_p_points_m[2], [0.05, 0.05, 0.0]);
        let no_pose = TagSighting {
            c_m_o: None,
            ..sighting
        };
        assert_eq!(
            sensor_sample(Some(&no_pose), &cam(), 0.1, FrameStamps::default()).n_points,
            0
        );
    }
}
