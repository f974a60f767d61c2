//! Pinhole camera without distortion: projection and pixel conversion.
//!
//! ViSP's vpCameraParameters (perspective projection without distortion) and
//! vpMeterPixelConversion: x = X/Z, y = Y/Z, u = u0 + px x, v = v0 + py y.
//! A point is visible iff Z > 0 and 0 ≤ u < width and 0 ≤ v < height.

use nalgebra::{Isometry3, Point3};

/// A point projected by a camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectedPoint {
    /// Normalized coordinates x = X/Z, y = Y/Z.
    pub x: f64,
    pub y: f64,
    /// Pixel coordinates u = u0 + px x, v = v0 + py y.
    pub u: f64,
    pub v: f64,
    /// Depth Z in the camera frame, m.
    pub z: f64,
    /// In front of the camera (Z > 0) and inside the image bounds.
    pub visible: bool,
}

/// Camera intrinsics (ViSP's vpCameraParameters without distortion) and size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub px: f64,
    pub py: f64,
    pub u0: f64,
    pub v0: f64,
    pub width: f64,
    pub height: f64,
}

impl Camera {
    /// The Viper s850's default eye-in-hand camera: 868, 869, 314.8, 254.1, 640×480.
    pub fn viper_default() -> Self {
        Self::new(868.0, 869.0, 314.8, 254.1, 640.0, 480.0)
    }

    /// Camera from its intrinsics (pixels) and image size (pixels).
    pub const fn new(px: f64, py: f64, u0: f64, v0: f64, width: f64, height: f64) -> Self {
        Self {
            px,
            py,
            u0,
            v0,
            width,
            height,
        }
    }

    /// Whether pixel (u, v) lies in the image: 0 ≤ u < width, 0 ≤ v < height
    /// (false for NaN).
    pub fn in_image(&self, u: f64, v: f64) -> bool {
        (0.0..self.width).contains(&u) && (0.0..self.height).contains(&v)
    }

    /// Projects a point given in the camera frame. At Z = 0 the coordinates
    /// are infinite or NaN and the point is not visible; never panics.
    pub fn project(&self, c_p: &Point3<f64>) -> ProjectedPoint {
        let z = c_p.z;
        let x = c_p.x / z;
        let y = c_p.y / z;
        let (u, v) = self.to_pixel(x, y);
        ProjectedPoint {
            x,
            y,
            u,
            v,
            z,
            visible: z > 0.0 && self.in_image(u, v),
        }
    }

    /// Projects a point given in the object frame, seen from pose cMo.
    pub fn project_from(&self, c_m_o: &Isometry3<f64>, o_p: &Point3<f64>) -> ProjectedPoint {
        self.project(&(c_m_o * o_p))
    }

    /// Normalized → pixel coordinates.
    pub fn to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        (self.u0 + self.px * x, self.v0 + self.py * y)
    }

    /// Pixel → normalized coordinates.
    pub fn to_normalized(&self, u: f64, v: f64) -> (f64, f64) {
        ((u - self.u0) / self.px, (v - self.v0) / self.py)
    }
}
