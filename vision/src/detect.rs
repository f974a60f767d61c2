//! AprilTag 36h11 detection through the AprilTag 3 C library (crate
//! `apriltag` 0.4 over `apriltag-sys`, which builds the library's own C
//! sources statically when no system `apriltag` is found by pkg-config:
//! nothing to install).
//!
//! **Conventions, converted here once.** AprilTag reports corners with the
//! centre of pixel (0, 0) at (0.5, 0.5); servod's camera model (and
//! `SensorSample`, the renderer, ViSP's `vpCameraParameters`) puts it at
//! (0, 0). [`TagSighting::corners_px`] is in servod's convention: the
//! detector's corners minus ½. The detector lists corners counter-clockwise
//! on screen from the tag's bottom-left (p0 = tag (−1, +1), p1 = (+1, +1),
//! p2 = (+1, −1), p3 = (−1, −1) with y down); servod's square target lists
//! them (−h, −h), (h, −h), (h, h), (−h, h) in the target frame (x right,
//! y down): so `corners_px = [p3, p2, p1, p0]` (checked against the
//! renderer's ground truth in the tests).
//!
//! **Pose and depth.** The tag pose cMo comes from the library's
//! `estimate_tag_pose` (homography, then orthogonal iteration, with the
//! known tag size = the outer black border); its frame is the target frame
//! above (z into the tag), so the depth Z of corner i is the z of cMo · oPᵢ.
//! The principal point handed to it is (u0 + ½, v0 + ½), the detector's own
//! convention.
//!
//! **Refinement.** The library's corners are then re-located on the border's
//! edges (`refine`, on by default): see that module for why.

use apriltag::{families::Tag36h11, Detector, Image, TagParams};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use shm_types::{CameraIntrinsics, ImageEncoding};

/// A frame to detect in: pixels borrowed (zero copy from shared memory).
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    pub encoding: ImageEncoding,
    pub width_px: usize,
    pub height_px: usize,
    pub stride_bytes: usize,
    pub pixels: &'a [u8],
    pub camera: CameraIntrinsics,
}

impl FrameView<'_> {
    /// Whether the sizes add up (the image service checks this too).
    pub fn is_consistent(&self) -> bool {
        let row = self.width_px * self.encoding.bytes_per_pixel();
        self.width_px > 0
            && self.height_px > 0
            && self.stride_bytes >= row
            && self.pixels.len() >= self.stride_bytes * (self.height_px - 1) + row
    }
}

/// Detector settings (the names of the library's fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorOptions {
    /// Detect quads on an image decimated by this factor (1 = full
    /// resolution; ViSP's Franka example uses 2). Corners are refined on the
    /// full-resolution image either way.
    pub quad_decimate: f32,
    /// Gaussian blur before quad detection, px (0 = none).
    pub quad_sigma: f32,
    pub threads: u8,
    /// Refine edges on the full image (the library's default, on).
    pub refine_edges: bool,
    /// Bits corrected when decoding (the library's example uses 2).
    pub max_hamming: usize,
    /// Re-locate the corners on the border's edges (`refine`): removes the
    /// library's biases of up to 0.2 px.
    pub refine_corners: bool,
}

impl Default for DetectorOptions {
    fn default() -> Self {
        Self {
            quad_decimate: 2.0,
            quad_sigma: 0.0,
            threads: 1,
            refine_edges: true,
            max_hamming: 2,
            refine_corners: true,
        }
    }
}

/// One detected tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagSighting {
    pub id: u32,
    pub hamming: u32,
    pub decision_margin: f32,
    /// Corners in servod's convention and order (see the module).
    pub corners_px: [[f64; 2]; 4],
    /// Tag (target) pose in the camera frame, when the pose estimate worked.
    pub c_m_o: Option<Isometry3<f64>>,
}

/// The detector and its grey scratch image (reused: no per-frame image allocation).
pub struct TagDetector {
    detector: Detector,
    grey: Option<Image>,
    pub options: DetectorOptions,
    /// Only this id is reported (None: the best-decided tag of any id).
    pub tag_id: Option<u32>,
    /// Tag size (outer black border), m.
    pub tag_size_m: f64,
}

impl std::fmt::Debug for TagDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TagDetector")
            .field("options", &self.options)
            .field("tag_id", &self.tag_id)
            .field("tag_size_m", &self.tag_size_m)
            .finish()
    }
}

/// Why the detector could not be made.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error("cannot create the AprilTag detector: {0}")]
    Create(String),
    #[error("tag size {0} m must be finite and positive")]
    TagSize(f64),
    #[error("quad_decimate {0} must be ≥ 1")]
    Decimate(f32),
}

impl TagDetector {
    pub fn new(
        options: DetectorOptions,
        tag_id: Option<u32>,
        tag_size_m: f64,
    ) -> Result<Self, DetectError> {
        if !(tag_size_m.is_finite() && tag_size_m > 0.0) {
            return Err(DetectError::TagSize(tag_size_m));
        }
        if !(options.quad_decimate.is_finite() && options.quad_decimate >= 1.0) {
            return Err(DetectError::Decimate(options.quad_decimate));
        }
        let mut detector = Detector::builder()
            .add_family_bits(Tag36h11::default(), options.max_hamming)
            .build()
            .map_err(|e| DetectError::Create(e.to_string()))?;
        detector.set_decimation(options.quad_decimate);
        detector.set_sigma(options.quad_sigma);
        detector.set_thread_number(options.threads.max(1));
        detector.set_refine_edges(options.refine_edges);
        Ok(Self {
            detector,
            grey: None,
            options,
            tag_id,
            tag_size_m,
        })
    }

    /// Copies (mono8) or converts (rgb8, ITU-R BT.601 luma) the frame into
    /// the grey scratch image.
    fn load(&mut self, f: &FrameView) -> Option<&Image> {
        if !f.is_consistent() {
            return None;
        }
        let fits = self
            .grey
            .as_ref()
            .is_some_and(|g| g.width() == f.width_px && g.height() == f.height_px);
        if !fits {
            self.grey = Image::zeros_with_alignment(f.width_px, f.height_px, 96).ok();
        }
        let grey = self.grey.as_mut()?;
        let stride = grey.stride();
        let dst = grey.as_slice_mut();
        for y in 0..f.height_px {
            let src = &f.pixels[y * f.stride_bytes..];
            let row = &mut dst[y * stride..y * stride + f.width_px];
            match f.encoding {
                ImageEncoding::Mono8 => row.copy_from_slice(&src[..f.width_px]),
                ImageEncoding::Rgb8 => {
                    for (x, g) in row.iter_mut().enumerate() {
                        let p = &src[3 * x..3 * x + 3];
                        let l =
                            299 * u32::from(p[0]) + 587 * u32::from(p[1]) + 114 * u32::from(p[2]);
                        *g = ((l + 500) / 1000) as u8;
                    }
                }
            }
        }
        self.grey.as_ref()
    }

    /// Detects the tag in `frame`: the wanted id (or any) with the best
    /// decision margin; None when no such tag is seen.
    pub fn detect(&mut self, frame: &FrameView) -> Option<TagSighting> {
        let camera = frame.camera;
        let (want, size) = (self.tag_id, self.tag_size_m);
        self.load(frame)?;
        let grey = self.grey.as_ref()?;
        let detections = self.detector.detect(grey);
        let best = detections
            .iter()
            .filter(|d| want.is_none_or(|id| d.id() as u32 == id))
            .max_by(|a, b| a.decision_margin().total_cmp(&b.decision_margin()))?;
        let p = best.corners();
        let c = |i: usize| [p[i][0] - 0.5, p[i][1] - 0.5];
        let mut corners = [c(3), c(2), c(1), c(0)];
        if self.options.refine_corners {
            let img = crate::refine::Grey {
                pixels: grey.as_slice(),
                width: grey.width(),
                height: grey.height(),
                stride: grey.stride(),
            };
            corners = crate::refine::refine_corners(&img, corners);
        }
        let params = TagParams {
            tagsize: size,
            fx: camera.px,
            fy: camera.py,
            cx: camera.u0 + 0.5,
            cy: camera.v0 + 0.5,
        };
        let c_m_o = best.estimate_tag_pose(&params).and_then(|pose| {
            let r = pose.rotation();
            let t = pose.translation();
            isometry(r.data(), t.data())
        });
        Some(TagSighting {
            id: best.id() as u32,
            hamming: best.hamming() as u32,
            decision_margin: best.decision_margin(),
            corners_px: corners,
            c_m_o,
        })
    }
}

/// cMo from the library's row-major 3×3 R and 3×1 t (None when not finite).
fn isometry(r: &[f64], t: &[f64]) -> Option<Isometry3<f64>> {
    if r.len() != 9 || t.len() != 3 || !shm_types::all_finite(r) || !shm_types::all_finite(t) {
        return None;
    }
    let m = Matrix3::from_row_slice(r);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m));
    Some(Isometry3::from_parts(
        Translation3::from(Vector3::new(t[0], t[1], t[2])),
        rot,
    ))
}
