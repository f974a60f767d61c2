//! `SensorSample`: what the cameras see, every period.

use crate::{all_finite, MalformedSample, FORMAT_VERSION, MAX_MARKERS, MAX_POINTS};
use iceoryx2::prelude::ZeroCopySend;

/// One observed point: normalized and pixel coordinates, depth, visibility.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::ImagePoint")]
pub struct ImagePoint {
    /// Normalized image coordinates x = X/Z, y = Y/Z (dimensionless).
    pub x: f64,
    pub y: f64,
    /// Pixel coordinates.
    pub u_px: f64,
    pub v_px: f64,
    /// Depth Z in the camera frame, m.
    pub z_m: f64,
    /// 1 when inside the image and in front of the camera, else 0.
    pub visible: u32,
    pub _pad: u32,
}

/// Pinhole intrinsics (no distortion) and image size.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::CameraIntrinsics")]
pub struct CameraIntrinsics {
    pub px: f64,
    pub py: f64,
    pub u0: f64,
    pub v0: f64,
    pub width_px: f64,
    pub height_px: f64,
}

/// An occluding object in the scene, as the eye-in-hand camera sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::Occluder")]
pub struct Occluder {
    /// 1 when the plant simulates an occluder.
    pub present: u32,
    /// 1 when it projects in front of the camera.
    pub visible: u32,
    /// Its centre as an image point.
    pub centre: ImagePoint,
    /// Radius of the sphere, m.
    pub radius_m: f64,
}

/// Sensor sample published by the plant on `<ns>/sensor`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::SensorSample")]
pub struct SensorSample {
    pub format_version: u32,
    /// Number of target points in `points`.
    pub n_points: u32,
    pub seq: u64,
    /// Monotonic clock at the exposure instant (when the image was taken,
    /// not when it was published), ns: servod pairs the sample with its
    /// joint history at this instant.
    pub stamp_ns: u64,
    /// Seq of the `JointState` taken at the same instant; 0 when the
    /// camera is a process of its own (then `stamp_ns` pairs it).
    pub joint_seq: u64,
    /// Eye-in-hand camera intrinsics.
    pub camera: CameraIntrinsics,
    /// Target points seen by the eye-in-hand camera.
    pub points: [ImagePoint; MAX_POINTS],
    /// The target model: each point in the target (object) frame, m, so the
    /// daemon can compute desired features from a desired pose.
    pub o_p_points_m: [[f64; 3]; MAX_POINTS],
    /// Target pose in the camera frame (PBVS measurement): translation, m.
    pub c_t_o_m: [f64; 3],
    /// Target orientation in the camera frame as θu, rad.
    pub c_thetau_o_rad: [f64; 3],
    pub occluder: Occluder,
    /// Number of end-effector markers seen by the eye-to-hand camera.
    pub n_markers: u32,
    /// Time between two frames of this camera, ns (≤ `MAX_FRAME_PERIOD_NS`,
    /// 1 s); 0 = unknown, then the sample is stale after servod's
    /// `max_sample_age`, else after `stale_frames` frame periods without a
    /// new one.
    pub frame_period_ns: u32,
    /// Eye-to-hand camera intrinsics.
    pub fixed_camera: CameraIntrinsics,
    /// Eye-to-hand camera pose in the robot base frame, row-major 3×4 [R | t].
    pub f_m_fc: [f64; 12],
    /// Marker positions in the end-effector frame, m.
    pub e_p_markers_m: [[f64; 3]; MAX_MARKERS],
    /// Markers as seen by the eye-to-hand camera.
    pub markers: [ImagePoint; MAX_MARKERS],
}

impl Default for SensorSample {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            n_points: 0,
            seq: 0,
            stamp_ns: 0,
            joint_seq: 0,
            camera: CameraIntrinsics::default(),
            points: [ImagePoint::default(); MAX_POINTS],
            o_p_points_m: [[0.0; 3]; MAX_POINTS],
            c_t_o_m: [0.0; 3],
            c_thetau_o_rad: [0.0; 3],
            occluder: Occluder::default(),
            n_markers: 0,
            frame_period_ns: 0,
            fixed_camera: CameraIntrinsics::default(),
            f_m_fc: [0.0; 12],
            e_p_markers_m: [[0.0; 3]; MAX_MARKERS],
            markers: [ImagePoint::default(); MAX_MARKERS],
        }
    }
}

fn point_finite(p: &ImagePoint) -> bool {
    all_finite(&[p.x, p.y, p.u_px, p.v_px, p.z_m])
}

impl SensorSample {
    /// The target points in use.
    pub fn points(&self) -> &[ImagePoint] {
        &self.points[..(self.n_points as usize).min(MAX_POINTS)]
    }

    /// The markers in use.
    pub fn markers(&self) -> &[ImagePoint] {
        &self.markers[..(self.n_markers as usize).min(MAX_MARKERS)]
    }

    /// Number of visible target points.
    pub fn visible_points(&self) -> usize {
        self.points().iter().filter(|p| p.visible == 1).count()
    }

    /// Checks version, counts, flags and finiteness of everything in use.
    pub fn validate(&self) -> Result<(), MalformedSample> {
        if self.format_version != FORMAT_VERSION {
            return Err(MalformedSample::FormatVersion(self.format_version));
        }
        if self.n_points as usize > MAX_POINTS {
            return Err(MalformedSample::Count("n_points", self.n_points));
        }
        if self.n_markers as usize > MAX_MARKERS {
            return Err(MalformedSample::Count("n_markers", self.n_markers));
        }
        if self.frame_period_ns > crate::MAX_FRAME_PERIOD_NS {
            return Err(MalformedSample::Count(
                "frame_period_ns",
                self.frame_period_ns,
            ));
        }
        let flags_ok = self
            .points()
            .iter()
            .chain(self.markers())
            .all(|p| p.visible <= 1)
            && self.occluder.present <= 1
            && self.occluder.visible <= 1;
        if !flags_ok {
            return Err(MalformedSample::Flag);
        }
        let c = &self.camera;
        if !all_finite(&[c.px, c.py, c.u0, c.v0, c.width_px, c.height_px]) {
            return Err(MalformedSample::NonFinite("camera"));
        }
        let model_ok = self.o_p_points_m[..self.n_points as usize]
            .iter()
            .all(|p| all_finite(p));
        if !self.points().iter().all(point_finite) || !model_ok {
            return Err(MalformedSample::NonFinite("points"));
        }
        if !(all_finite(&self.c_t_o_m) && all_finite(&self.c_thetau_o_rad)) {
            return Err(MalformedSample::NonFinite("c_t_o/c_thetau_o"));
        }
        if self.occluder.present == 1
            && !(point_finite(&self.occluder.centre) && self.occluder.radius_m.is_finite())
        {
            return Err(MalformedSample::NonFinite("occluder"));
        }
        if self.n_markers > 0 {
            let f = &self.fixed_camera;
            let markers_ok = self.markers().iter().all(point_finite)
                && all_finite(&self.f_m_fc)
                && all_finite(&[f.px, f.py, f.u0, f.v0, f.width_px, f.height_px])
                && self.e_p_markers_m[..self.n_markers as usize]
                    .iter()
                    .all(|p| all_finite(p));
            if !markers_ok {
                return Err(MalformedSample::NonFinite("markers"));
            }
        }
        Ok(())
    }
}
