//! Pinhole camera without distortion: projection and pixel conversion.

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
        todo!()
    }

    /// Projects a point given in the camera frame.
    pub fn project(&self, c_p: &Point3<f64>) -> ProjectedPoint {
        todo!()
    }

    /// Projects a point given in the object frame, seen from pose cMo.
    pub fn project_from(&self, c_m_o: &Isometry3<f64>, o_p: &Point3<f64>) -> ProjectedPoint {
        todo!()
    }

    /// Normalized → pixel coordinates.
    pub fn to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        todo!()
    }

    /// Pixel → normalized coordinates.
    pub fn to_normalized(&self, u: f64, v: f64) -> (f64, f64) {
        todo!()
    }
}
