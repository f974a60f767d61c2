//! A software renderer of the planar targets servod servoes on, as a pinhole
//! camera sees them: deterministic, no GPU, with the ground truth beside
//! the image.
//!
//! - [`Target::Tag`]: an AprilTag 36h11 board (the tag, its size being the
//!   outer black border as AprilTag defines it, on a white margin);
//! - [`Target::Dots`]: black discs on a white board, at the target points
//!   viper-sim uses today.
//!
//! **Pixel convention** (every function of this crate): the centre of pixel
//! (i, j) is at (u, v) = (i, j), so the pixel covers [i − ½, i + ½] ×
//! [j − ½, j + ½]; projection is `u = u0 + px·X/Z`, `v = v0 + py·Y/Z` (ViSP's
//! and `SensorSample`'s convention). AprilTag reports corners with that
//! centre at (i + ½, j + ½): a consumer of its corners subtracts ½ once.
//!
//! **Anti-aliasing**: a pixel whose four corners and centre see the same
//! shade is that shade; any other pixel is the mean of `supersample²`
//! samples on a regular grid inside it (16² by default), so an edge's
//! position is quantised to 1/256 of a pixel's area. A feature thinner
//! than a pixel that touches neither corners nor centre can be missed
//! (then it is unreadable anyway).
//!
//! Noise: optional zero-mean Gaussian noise of `noise_sigma` grey levels,
//! from a ChaCha RNG seeded by (seed, frame index): the same frame index
//! renders the same image.

pub mod tag36h11;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shm_types::{CameraIntrinsics, ImageEncoding};

/// Grey levels: white paper, black ink, background behind the board.
pub const PAPER: u8 = 235;
pub const INK: u8 = 20;
pub const BACKGROUND: u8 = 112;
/// The background's colour in rgb8 frames (the board is grey either way).
pub const BACKGROUND_RGB: [u8; 3] = [96, 112, 136];

/// An AprilTag 36h11 board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagBoard {
    /// Tag id, < 587.
    pub id: u32,
    /// Side of the outer black border, m (AprilTag's tag size).
    pub size_m: f64,
    /// White paper around the black border, m (at least one cell, size/8,
    /// for a detector to find the tag).
    pub margin_m: f64,
}

impl TagBoard {
    /// A board with a margin of two cells.
    pub fn new(id: u32, size_m: f64) -> Self {
        Self {
            id,
            size_m,
            margin_m: size_m / 4.0,
        }
    }

    /// The four outer corners of the black border in the target frame (z =
    /// 0, x right, y down as seen from the front), in viper-sim's square
    /// target order: (−h, −h), (h, −h), (h, h), (−h, h).
    pub fn corners_m(&self) -> [[f64; 3]; 4] {
        let h = self.size_m / 2.0;
        [[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]
    }

    /// Whether the tag's cell (column, row) of the 8 × 8 black-bordered
    /// square is white: bit i of the code (most significant first) sits at
    /// (BIT_X[i], BIT_Y[i]), as AprilTag's `apriltag_to_image` draws it.
    pub fn cell_white(&self, col: usize, row: usize) -> bool {
        self.cells() & (1u64 << (row * 8 + col)) != 0
    }

    /// The 64 cells of the black-bordered square as bits (row × 8 + column).
    pub fn cells(&self) -> u64 {
        let code = tag36h11::CODES[self.id as usize % tag36h11::CODES.len()];
        (0..tag36h11::NBITS)
            .filter(|i| code & (1u64 << (tag36h11::NBITS - 1 - i)) != 0)
            .fold(0, |acc, i| {
                acc | 1u64
                    << (usize::from(tag36h11::BIT_Y[i]) * 8 + usize::from(tag36h11::BIT_X[i]))
            })
    }
}

/// Black discs on a white board.
#[derive(Debug, Clone, PartialEq)]
pub struct DotsBoard {
    /// Disc centres in the target plane (x, y; z = 0), m.
    pub centres_m: Vec<[f64; 2]>,
    pub radius_m: f64,
    /// White paper beyond the outermost disc edges, m.
    pub margin_m: f64,
}

/// What the camera looks at.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    Tag(TagBoard),
    Dots(DotsBoard),
}

/// Rendering settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Samples per side of an edge pixel (≥ 1).
    pub supersample: u32,
    /// Standard deviation of the Gaussian noise, grey levels (0 = none).
    pub noise_sigma: f64,
    pub seed: u64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            supersample: 16,
            noise_sigma: 0.0,
            seed: 0,
        }
    }
}

/// The ground truth of one render: the target's feature points (tag
/// corners, disc centres) projected, in this crate's pixel convention.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// (u, v) px of each feature point, in the target's order.
    pub points_px: Vec<[f64; 2]>,
    /// Depth of each point in the camera frame, m.
    pub depths_m: Vec<f64>,
    /// Whether every point is in front of the camera and inside the image.
    pub all_visible: bool,
}

/// Why a render was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    #[error("output buffer of {got} bytes, {need} needed")]
    Buffer { got: usize, need: usize },
    #[error("image size {0}×{1} is empty or not the intrinsics'")]
    Size(u32, u32),
    #[error("tag id {0} is beyond the 587 of 36h11")]
    TagId(u32),
}

/// Grey level of the target at plane point (x, y), m, or None off the board
/// (`cells`: the tag's cells, [`TagBoard::cells`]).
fn shade(target: &Target, cells: u64, x: f64, y: f64) -> Option<u8> {
    match target {
        Target::Tag(t) => {
            let half_board = t.size_m / 2.0 + t.margin_m;
            if x.abs() > half_board || y.abs() > half_board {
                return None;
            }
            let cell = t.size_m / tag36h11::WIDTH_AT_BORDER as f64;
            let (cx, cy) = (x / cell + 4.0, y / cell + 4.0);
            if !(0.0..8.0).contains(&cx) || !(0.0..8.0).contains(&cy) {
                return Some(PAPER);
            }
            let white = cells & (1u64 << ((cy as usize) * 8 + cx as usize)) != 0;
            Some(if white { PAPER } else { INK })
        }
        Target::Dots(d) => {
            let r = d.radius_m + d.margin_m;
            let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for c in &d.centres_m {
                x0 = x0.min(c[0] - r);
                x1 = x1.max(c[0] + r);
                y0 = y0.min(c[1] - r);
                y1 = y1.max(c[1] + r);
            }
            if !(x0..=x1).contains(&x) || !(y0..=y1).contains(&y) {
                return None;
            }
            let r2 = d.radius_m * d.radius_m;
            let inked = d
                .centres_m
                .iter()
                .any(|c| (x - c[0]).powi(2) + (y - c[1]).powi(2) <= r2);
            Some(if inked { INK } else { PAPER })
        }
    }
}

/// The target's feature points in its frame.
pub fn feature_points_m(target: &Target) -> Vec<[f64; 3]> {
    match target {
        Target::Tag(t) => t.corners_m().to_vec(),
        Target::Dots(d) => d.centres_m.iter().map(|c| [c[0], c[1], 0.0]).collect(),
    }
}

/// Projects the target's feature points (the ground truth of a render).
pub fn truth(target: &Target, c_m_o: &Isometry3<f64>, cam: &CameraIntrinsics) -> Truth {
    let mut t = Truth {
        points_px: Vec::new(),
        depths_m: Vec::new(),
        all_visible: true,
    };
    for p in feature_points_m(target) {
        let c = c_m_o * Point3::from(p);
        let (u, v) = (cam.u0 + cam.px * c.x / c.z, cam.v0 + cam.py * c.y / c.z);
        let inside = c.z > 0.0
            && (-0.5..cam.width_px - 0.5).contains(&u)
            && (-0.5..cam.height_px - 0.5).contains(&v);
        t.all_visible &= inside;
        t.points_px.push([u, v]);
        t.depths_m.push(c.z);
    }
    t
}

/// Image → target-plane map of a pose: (a, b, c) = H⁻¹ (u, v, 1) is the plane
/// point (a/c, b/c), in front of the camera when c > 0 (its depth is 1/c).
fn image_to_plane(c_m_o: &Isometry3<f64>, cam: &CameraIntrinsics) -> Option<Matrix3<f64>> {
    let r = c_m_o.rotation.to_rotation_matrix();
    let t = c_m_o.translation.vector;
    let k_inv = Matrix3::new(
        1.0 / cam.px,
        0.0,
        -cam.u0 / cam.px,
        0.0,
        1.0 / cam.py,
        -cam.v0 / cam.py,
        0.0,
        0.0,
        1.0,
    );
    let m = Matrix3::from_columns(&[r.matrix().column(0).into(), r.matrix().column(1).into(), t]);
    m.try_inverse().map(|m_inv| m_inv * k_inv)
}

/// Renders frames of one target; holds the per-frame scratch buffers.
#[derive(Debug, Clone)]
pub struct Renderer {
    pub target: Target,
    pub options: Options,
    /// Shade at every pixel corner, (width + 1) × (height + 1); 0 = off board.
    corners: Vec<u8>,
}

impl Renderer {
    pub fn new(target: Target, options: Options) -> Result<Self, RenderError> {
        if let Target::Tag(t) = &target {
            if t.id as usize >= tag36h11::CODES.len() {
                return Err(RenderError::TagId(t.id));
            }
        }
        Ok(Self {
            target,
            options,
            corners: Vec::new(),
        })
    }

    /// Bytes of a tightly packed frame.
    pub fn frame_bytes(cam: &CameraIntrinsics, encoding: ImageEncoding) -> usize {
        cam.width_px as usize * cam.height_px as usize * encoding.bytes_per_pixel()
    }

    /// Renders the view of the camera at `c_m_o` (target pose in the camera
    /// frame) into `out` (rows of `width × bytes per pixel`, packed) and
    /// returns the ground truth. `frame_index` seeds the noise.
    pub fn render(
        &mut self,
        c_m_o: &Isometry3<f64>,
        cam: &CameraIntrinsics,
        encoding: ImageEncoding,
        frame_index: u64,
        out: &mut [u8],
    ) -> Result<Truth, RenderError> {
        let (w, h) = (cam.width_px as usize, cam.height_px as usize);
        if w == 0 || h == 0 || w as f64 != cam.width_px || h as f64 != cam.height_px {
            return Err(RenderError::Size(w as u32, h as u32));
        }
        let need = Self::frame_bytes(cam, encoding);
        if out.len() < need {
            return Err(RenderError::Buffer {
                got: out.len(),
                need,
            });
        }
        let hinv = image_to_plane(c_m_o, cam);
        let cells = match &self.target {
            Target::Tag(t) => t.cells(),
            Target::Dots(_) => 0,
        };
        let look = |u: f64, v: f64| -> u8 {
            let Some(hinv) = &hinv else { return 0 };
            let p = hinv * Vector3::new(u, v, 1.0);
            if p.z <= 0.0 {
                return 0;
            }
            shade(&self.target, cells, p.x / p.z, p.y / p.z).unwrap_or(0)
        };
        let mut corners = std::mem::take(&mut self.corners);
        corners.clear();
        for j in 0..=h {
            for i in 0..=w {
                corners.push(look(i as f64 - 0.5, j as f64 - 0.5));
            }
        }
        let s = self.options.supersample.max(1) as usize;
        let bpp = encoding.bytes_per_pixel();
        let mut rng = ChaCha8Rng::seed_from_u64(
            self.options.seed ^ frame_index.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        let sigma = self.options.noise_sigma;
        let mut spare_noise: Option<f64> = None;
        for j in 0..h {
            for i in 0..w {
                let c = [
                    corners[j * (w + 1) + i],
                    corners[j * (w + 1) + i + 1],
                    corners[(j + 1) * (w + 1) + i],
                    corners[(j + 1) * (w + 1) + i + 1],
                ];
                let centre = look(i as f64, j as f64);
                let uniform = c.iter().all(|&x| x == centre);
                // Mean of grey levels and of "off board" weight.
                let (grey, off) = if uniform {
                    if centre == 0 {
                        (0.0, 1.0)
                    } else {
                        (f64::from(centre), 0.0)
                    }
                } else {
                    let (mut sum, mut off_n) = (0.0, 0usize);
                    for b in 0..s {
                        for a in 0..s {
                            let u = i as f64 - 0.5 + (a as f64 + 0.5) / s as f64;
                            let v = j as f64 - 0.5 + (b as f64 + 0.5) / s as f64;
                            match look(u, v) {
                                0 => off_n += 1,
                                g => sum += f64::from(g),
                            }
                        }
                    }
                    let n = (s * s) as f64;
                    (sum / n, off_n as f64 / n)
                };
                let noise = if sigma > 0.0 {
                    sigma * gaussian(&mut rng, &mut spare_noise)
                } else {
                    0.0
                };
                let px = &mut out[(j * w + i) * bpp..(j * w + i + 1) * bpp];
                if bpp == 1 {
                    px[0] = quantise(grey + off * f64::from(BACKGROUND) + noise);
                } else {
                    for (k, b) in px.iter_mut().enumerate() {
                        *b = quantise(grey + off * f64::from(BACKGROUND_RGB[k]) + noise);
                    }
                }
            }
        }
        self.corners = corners;
        Ok(truth(&self.target, c_m_o, cam))
    }
}

fn quantise(x: f64) -> u8 {
    x.round().clamp(0.0, 255.0) as u8
}

/// A standard normal draw (Box–Muller, the second value kept for the next call).
fn gaussian(rng: &mut ChaCha8Rng, spare: &mut Option<f64>) -> f64 {
    if let Some(z) = spare.take() {
        return z;
    }
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let a = 2.0 * std::f64::consts::PI * u2;
    *spare = Some(r * a.sin());
    r * a.cos()
}

/// Writes a mono8 or rgb8 frame as binary PGM (P5) or PPM (P6).
pub fn write_pnm(
    path: &std::path::Path,
    encoding: ImageEncoding,
    width: usize,
    height: usize,
    pixels: &[u8],
) -> std::io::Result<()> {
    use std::io::Write;
    let magic = match encoding {
        ImageEncoding::Mono8 => "P5",
        ImageEncoding::Rgb8 => "P6",
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    write!(f, "{magic}\n{width} {height}\n255\n")?;
    f.write_all(&pixels[..width * height * encoding.bytes_per_pixel()])?;
    f.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn cam() -> CameraIntrinsics {
        CameraIntrinsics {
            px: 600.0,
            py: 600.0,
            u0: 319.5,
            v0: 239.5,
            width_px: 640.0,
            height_px: 480.0,
        }
    }

    fn facing(z: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(0.0, 0.0, z), UnitQuaternion::identity())
    }

    #[test]
    fn a_fronto_parallel_tag_has_the_table_cells_and_exact_edges() {
        // 0.08 m at 0.6 m, px 600: 80 px, 10 px per cell, corners at ±40 px.
        let board = TagBoard::new(0, 0.08);
        let mut r = Renderer::new(Target::Tag(board), Options::default()).unwrap();
        let mut img = vec![0u8; 640 * 480];
        let t = r
            .render(&facing(0.6), &cam(), ImageEncoding::Mono8, 0, &mut img)
            .unwrap();
        assert!(t.all_visible);
        assert!(
            (t.points_px[0][0] - 279.5).abs() < 1e-9,
            "{:?}",
            t.points_px
        );
        let at = |img: &[u8], u: usize, v: usize| img[v * 640 + u];
        // The black border, the white margin, and a data cell as the code says.
        assert_eq!(at(&img, 285, 240), INK, "left border cell");
        assert_eq!(at(&img, 275, 240), PAPER, "white margin");
        assert_eq!(at(&img, 200, 240), BACKGROUND, "off the board");
        let white = board.cell_white(1, 1);
        assert_eq!(
            at(&img, 295, 215),
            if white { PAPER } else { INK },
            "cell (1,1)"
        );
        // A vertical edge through the middle of column 279 (u = 279.5 −
        // 40 = ... the corner u 279.5 falls on the boundary between pixels
        // 279 and 280): move the tag by a quarter pixel and the edge pixel
        // takes a quarter of the ink.
        let shifted = Isometry3::from_parts(
            Translation3::new(-0.25 / 600.0 * 0.6, 0.0, 0.6),
            UnitQuaternion::identity(),
        );
        r.render(&shifted, &cam(), ImageEncoding::Mono8, 0, &mut img)
            .unwrap();
        let expect = 0.75 * f64::from(PAPER) + 0.25 * f64::from(INK);
        assert!(
            (f64::from(at(&img, 279, 240)) - expect).abs() <= 1.0,
            "edge pixel {} ≈ {expect}",
            at(&img, 279, 240)
        );
    }

    #[test]
    fn noise_is_seeded_by_frame_and_zero_mean() {
        let board = TagBoard::new(3, 0.08);
        let opts = Options {
            noise_sigma: 4.0,
            seed: 7,
            ..Options::default()
        };
        let mut r = Renderer::new(Target::Tag(board), opts).unwrap();
        let (mut a, mut b, mut c) = (
            vec![0u8; 640 * 480],
            vec![0u8; 640 * 480],
            vec![0u8; 640 * 480],
        );
        let pose = facing(0.5);
        r.render(&pose, &cam(), ImageEncoding::Mono8, 5, &mut a)
            .unwrap();
        r.render(&pose, &cam(), ImageEncoding::Mono8, 5, &mut b)
            .unwrap();
        r.render(&pose, &cam(), ImageEncoding::Mono8, 6, &mut c)
            .unwrap();
        assert_eq!(a, b, "same frame index, same image");
        assert_ne!(a, c, "another frame, other noise");
        // Background region: mean ≈ BACKGROUND, spread ≈ sigma.
        let bg: Vec<f64> = (0..100).map(|u| f64::from(a[10 * 640 + u])).collect();
        let mean = bg.iter().sum::<f64>() / 100.0;
        let sd = (bg.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 99.0).sqrt();
        assert!((mean - f64::from(BACKGROUND)).abs() < 1.5, "mean {mean}");
        assert!((2.5..6.0).contains(&sd), "sd {sd}");
    }

    #[test]
    fn dots_render_black_discs_and_rgb_has_three_channels() {
        let dots = DotsBoard {
            centres_m: vec![[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]],
            radius_m: 0.01,
            margin_m: 0.02,
        };
        let mut r = Renderer::new(Target::Dots(dots), Options::default()).unwrap();
        let mut img = vec![0u8; 640 * 480 * 3];
        let t = r
            .render(&facing(0.6), &cam(), ImageEncoding::Rgb8, 0, &mut img)
            .unwrap();
        let [u, v] = t.points_px[2];
        let i = (v.round() as usize * 640 + u.round() as usize) * 3;
        assert_eq!(&img[i..i + 3], &[INK; 3], "a disc centre is ink");
        assert_eq!(&img[0..3], &BACKGROUND_RGB, "the corner is background");
    }

    #[test]
    fn bad_sizes_and_ids_are_refused() {
        assert!(Renderer::new(Target::Tag(TagBoard::new(587, 0.1)), Options::default()).is_err());
        let mut r = Renderer::new(Target::Tag(TagBoard::new(0, 0.1)), Options::default()).unwrap();
        let mut small = vec![0u8; 10];
        assert!(r
            .render(&facing(0.5), &cam(), ImageEncoding::Mono8, 0, &mut small)
            .is_err());
    }
}
