//! The simulated world the cameras see: the target (fixed in the base frame,
//! placed from its pose cMo at the initial q), an optional spherical occluder
//! (fixed in the target frame or moving on a segment), and an optional
//! eye-to-hand camera watching markers attached to the end effector.
//!
//! `Scene::observe` fills a `SensorSample` from the end-effector pose fMe;
//! it allocates nothing.

use crate::config::{default_markers, OccluderConfig, PlantConfig, TargetConfig, TargetLayout};
use kinematics::{twist, Camera, ProjectedPoint};
use nalgebra::{Isometry3, Point3, Vector3};
use shm_types::{CameraIntrinsics, ImagePoint, Occluder, SensorSample, MAX_MARKERS, MAX_POINTS};

/// An occluding sphere moving back and forth between two points of the
/// target frame (a fixed one has start = end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OccluderMotion {
    pub radius_m: f64,
    pub o_p_start: Vector3<f64>,
    pub o_p_end: Vector3<f64>,
    /// start → end → start, s.
    pub period_s: f64,
}

impl OccluderMotion {
    fn from_config(c: &OccluderConfig) -> Self {
        let start = Vector3::from(c.o_p_start_m);
        Self {
            radius_m: c.radius_m,
            o_p_start: start,
            o_p_end: c.o_p_end_m.map(Vector3::from).unwrap_or(start),
            period_s: c.period_s,
        }
    }

    /// Centre in the target frame at time t: a triangle wave along the segment.
    pub fn o_p(&self, time_s: f64) -> Point3<f64> {
        let phase = (time_s / self.period_s).rem_euclid(1.0);
        let s = 1.0 - (2.0 * phase - 1.0).abs();
        Point3::from(self.o_p_start + (self.o_p_end - self.o_p_start) * s)
    }
}

/// The eye-to-hand camera and the markers it watches.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedCamera {
    pub camera: Camera,
    pub intrinsics: CameraIntrinsics,
    /// Camera pose in the base frame.
    pub f_m_fc: Isometry3<f64>,
    /// Marker positions in the end-effector frame, m.
    pub e_p_markers: [[f64; 3]; MAX_MARKERS],
    pub n_markers: usize,
}

/// Everything the cameras see.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub camera: Camera,
    pub intrinsics: CameraIntrinsics,
    /// End effector → eye-in-hand camera.
    pub e_m_c: Isometry3<f64>,
    /// Target pose in the base frame (constant).
    pub f_m_o: Isometry3<f64>,
    /// Target model, target frame, m.
    pub o_points: [[f64; 3]; MAX_POINTS],
    pub n_points: usize,
    pub occluder: Option<OccluderMotion>,
    pub fixed: Option<FixedCamera>,
}

/// The target points of a layout, in the target plane z = 0.
pub fn target_points(t: &TargetConfig) -> Vec<[f64; 3]> {
    let half = t.size_m / 2.0;
    match t.layout {
        TargetLayout::Square => {
            vec![
                [-half, -half, 0.0],
                [half, -half, 0.0],
                [half, half, 0.0],
                [-half, half, 0.0],
            ]
        }
        TargetLayout::Grid => {
            let step = t.size_m / (t.cols - 1) as f64;
            let y0 = (t.rows - 1) as f64 / 2.0;
            let grid = (0..t.rows).flat_map(|r| (0..t.cols).map(move |c| (r, c)));
            grid.map(|(r, c)| [-half + c as f64 * step, (r as f64 - y0) * step, 0.0])
                .collect()
        }
        TargetLayout::Ring => (0..t.n_points)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / t.n_points as f64;
                [half * a.cos(), half * a.sin(), 0.0]
            })
            .collect(),
    }
}

/// Camera pose looking from `eye` at `at` (base frame); image y points to −z.
pub fn look_at(eye: [f64; 3], at: [f64; 3]) -> Isometry3<f64> {
    Isometry3::face_towards(&Point3::from(eye), &Point3::from(at), &-Vector3::z())
}

impl Scene {
    /// Builds the scene of a validated configuration; `f_m_e0` is the end
    /// effector pose at the initial q, where the target pose cMo is given.
    pub fn new(cfg: &PlantConfig, f_m_e0: &Isometry3<f64>) -> Self {
        let e_m_c = twist::pose(cfg.camera.e_t_c_m, cfg.camera.e_thetau_c_rad);
        let c_m_o0 = twist::pose(cfg.target.c_t_o_m, cfg.target.c_thetau_o_rad);
        let mut o_points = [[0.0; 3]; MAX_POINTS];
        let pts = target_points(&cfg.target);
        let n_points = pts.len().min(MAX_POINTS);
        o_points[..n_points].copy_from_slice(&pts[..n_points]);
        let occluder = cfg
            .occluder
            .enabled
            .then(|| OccluderMotion::from_config(&cfg.occluder));
        let fixed = cfg.fixed_camera.enabled.then(|| {
            let fc = &cfg.fixed_camera;
            let markers = fc.e_p_markers_m.clone().unwrap_or_else(default_markers);
            let n = markers.len().min(MAX_MARKERS);
            let mut e_p_markers = [[0.0; 3]; MAX_MARKERS];
            e_p_markers[..n].copy_from_slice(&markers[..n]);
            FixedCamera {
                camera: fc.intrinsics.camera(),
                intrinsics: fc.intrinsics.wire(),
                f_m_fc: look_at(fc.position_m, fc.look_at_m),
                e_p_markers,
                n_markers: n,
            }
        });
        Self {
            camera: cfg.camera.intrinsics.camera(),
            intrinsics: cfg.camera.intrinsics.wire(),
            e_m_c,
            f_m_o: f_m_e0 * e_m_c * c_m_o0,
            o_points,
            n_points,
            occluder,
            fixed,
        }
    }

    /// Target pose in the camera frame for an end-effector pose: cMo = (fMe eMc)⁻¹ fMo.
    pub fn c_m_o(&self, f_m_e: &Isometry3<f64>) -> Isometry3<f64> {
        (f_m_e * self.e_m_c).inverse() * self.f_m_o
    }

    /// Fills everything of `out` but seq, stamp_ns and joint_seq.
    pub fn observe(&self, f_m_e: &Isometry3<f64>, time_s: f64, out: &mut SensorSample) {
        let c_m_o = self.c_m_o(f_m_e);
        let occluder_c = self.occluder.map(|o| (c_m_o * o.o_p(time_s), o.radius_m));
        out.camera = self.intrinsics;
        out.n_points = self.n_points as u32;
        for i in 0..MAX_POINTS {
            out.points[i] = ImagePoint::default();
            out.o_p_points_m[i] = [0.0; 3];
        }
        for i in 0..self.n_points {
            let o_p = Point3::from(self.o_points[i]);
            let c_p = c_m_o * o_p;
            let mut p = image_point(&self.camera.project(&c_p));
            if let Some((centre, radius)) = occluder_c {
                if hides(&centre, radius, &c_p) {
                    p.visible = 0;
                }
            }
            out.points[i] = p;
            out.o_p_points_m[i] = self.o_points[i];
        }
        let t = c_m_o.translation.vector;
        let tu = twist::thetau(&c_m_o.rotation.to_rotation_matrix());
        out.c_t_o_m = [t.x, t.y, t.z];
        out.c_thetau_o_rad = [tu.x, tu.y, tu.z];
        out.occluder = match (self.occluder, occluder_c) {
            (Some(o), Some((centre, _))) => {
                let c = self.camera.project(&centre);
                Occluder {
                    present: 1,
                    visible: u32::from(c.z > 0.0),
                    centre: image_point(&c),
                    radius_m: o.radius_m,
                }
            }
            _ => Occluder::default(),
        };
        self.observe_markers(f_m_e, out);
    }

    fn observe_markers(&self, f_m_e: &Isometry3<f64>, out: &mut SensorSample) {
        for i in 0..MAX_MARKERS {
            out.markers[i] = ImagePoint::default();
            out.e_p_markers_m[i] = [0.0; 3];
        }
        let Some(fixed) = &self.fixed else {
            out.n_markers = 0;
            out.fixed_camera = CameraIntrinsics::default();
            out.f_m_fc = [0.0; 12];
            return;
        };
        out.n_markers = fixed.n_markers as u32;
        out.fixed_camera = fixed.intrinsics;
        out.f_m_fc = row_major_3x4(&fixed.f_m_fc);
        let fc_m_e = fixed.f_m_fc.inverse() * f_m_e;
        for i in 0..fixed.n_markers {
            let e_p = Point3::from(fixed.e_p_markers[i]);
            out.markers[i] = image_point(&fixed.camera.project_from(&fc_m_e, &e_p));
            out.e_p_markers_m[i] = fixed.e_p_markers[i];
        }
    }
}

/// True when the sphere (centre, radius; camera frame) lies on the line of
/// sight from the camera centre to `c_p`, in front of the point.
pub fn hides(centre: &Point3<f64>, radius: f64, c_p: &Point3<f64>) -> bool {
    let p = c_p.coords;
    let pp = p.dot(&p);
    if pp <= 0.0 {
        return false;
    }
    let s = (centre.coords.dot(&p) / pp).clamp(0.0, 1.0);
    (centre.coords - p * s).norm() < radius && s < 1.0
}

/// [R | t] of a pose, row-major 3×4.
pub fn row_major_3x4(m: &Isometry3<f64>) -> [f64; 12] {
    let r = m.rotation.to_rotation_matrix();
    let t = m.translation.vector;
    let mut out = [0.0; 12];
    for i in 0..3 {
        for j in 0..3 {
            out[4 * i + j] = r[(i, j)];
        }
        out[4 * i + 3] = t[i];
    }
    out
}

/// Wire form of a projected point. A point on the camera plane (Z = 0)
/// projects to infinity: it is reported as an invisible zero point.
pub fn image_point(p: &ProjectedPoint) -> ImagePoint {
    if !shm_types::all_finite(&[p.x, p.y, p.u, p.v, p.z]) {
        return ImagePoint::default();
    }
    ImagePoint {
        x: p.x,
        y: p.y,
        u_px: p.u,
        v_px: p.v,
        z_m: p.z,
        visible: u32::from(p.visible),
        _pad: 0,
    }
}
