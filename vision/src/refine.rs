//! Sub-pixel refinement of a tag's corners: each side of the black border
//! is re-located along its normal by the integral of the normalised
//! intensity profile (for a step edge blurred by any symmetric kernel —
//! the pixel's area, the lens — the integral of (I − black)/(white − black)
//! across the edge is the distance to the edge), at one point per pixel of
//! the side's middle 70 %; a line is fitted to them (total least squares)
//! and adjacent lines are intersected.
//!
//! Why: the AprilTag library's own corners carry biases of up to 0.2 px on
//! edges that run along the pixel grid (measured against the renderer's
//! ground truth, vision/tests/accuracy.rs); the refinement removes them and
//! averages noise along the whole side. Pixel convention: servod's (pixel
//! centres at integers), the image sampled bilinearly.

/// A grey image borrowed row-major.
#[derive(Debug, Clone, Copy)]
pub struct Grey<'a> {
    pub pixels: &'a [u8],
    pub width: usize,
    pub height: usize,
    pub stride: usize,
}

impl Grey<'_> {
    /// Bilinear sample at (u, v); None outside the image.
    fn at(&self, u: f64, v: f64) -> Option<f64> {
        if !(u >= 0.0 && v >= 0.0) {
            return None;
        }
        let (i, j) = (u.floor() as usize, v.floor() as usize);
        if i + 1 >= self.width || j + 1 >= self.height {
            return None;
        }
        let (fu, fv) = (u - i as f64, v - j as f64);
        let p = |x: usize, y: usize| f64::from(self.pixels[y * self.stride + x]);
        let top = p(i, j) * (1.0 - fu) + p(i + 1, j) * fu;
        let bottom = p(i, j + 1) * (1.0 - fu) + p(i + 1, j + 1) * fu;
        Some(top * (1.0 - fv) + bottom * fv)
    }
}

/// Profile step along the normal, px.
const STEP: f64 = 0.25;
/// Smallest black-to-white contrast a profile must show, grey levels.
const MIN_CONTRAST: f64 = 20.0;
/// Largest correction accepted, px (beyond it the library's corner stays).
const MAX_SHIFT: f64 = 1.5;

/// A line as a point and a unit direction.
type Line = ([f64; 2], [f64; 2]);

/// The refined line of the side a → b, the black interior on the side of `inside`.
fn refine_side(img: &Grey, a: [f64; 2], b: [f64; 2], inside: [f64; 2]) -> Option<Line> {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    let d = [dx / len, dy / len];
    let mut n = [-d[1], d[0]];
    let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    if (inside[0] - mid[0]) * n[0] + (inside[1] - mid[1]) * n[1] < 0.0 {
        n = [-n[0], -n[1]];
    }
    // Half-width of the profile: within the black border (a cell is 1/8
    // of the side) and the white margin (at least a cell).
    let r = (0.35 * len / 8.0).min(4.0);
    if r < 1.0 {
        return None;
    }
    let k = (r / STEP).floor() as i64;
    // The profile spans exactly ±k steps.
    let r = k as f64 * STEP;
    let mut pts: Vec<[f64; 2]> = Vec::new();
    let count = (0.7 * len).floor() as usize;
    for s in 0..count {
        let t = 0.15 * len + s as f64 + 0.5;
        let base = [a[0] + d[0] * t, a[1] + d[1] * t];
        let mut profile = Vec::with_capacity(2 * k as usize + 1);
        for q in -k..=k {
            let o = q as f64 * STEP;
            match img.at(base[0] + n[0] * o, base[1] + n[1] * o) {
                Some(v) => profile.push(v),
                None => break,
            }
        }
        if profile.len() != 2 * k as usize + 1 {
            continue;
        }
        let ends = (0.5 / STEP) as usize + 1;
        let white = profile[..ends].iter().sum::<f64>() / ends as f64;
        let black = profile[profile.len() - ends..].iter().sum::<f64>() / ends as f64;
        if white - black < MIN_CONTRAST {
            continue;
        }
        // ∫ normalised intensity (trapezoids) from −r to r = edge offset + r.
        let f: Vec<f64> = profile
            .iter()
            .map(|v| (v - black) / (white - black))
            .collect();
        let integral = STEP * (f.iter().sum::<f64>() - 0.5 * (f[0] + f[f.len() - 1]));
        let e = integral - r;
        pts.push([base[0] + n[0] * e, base[1] + n[1] * e]);
    }
    fit_line(&pts)
}

/// Total-least-squares line through points (at least 4).
fn fit_line(pts: &[[f64; 2]]) -> Option<Line> {
    if pts.len() < 4 {
        return None;
    }
    let n = pts.len() as f64;
    let c = [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (x, y) = (p[0] - c[0], p[1] - c[1]);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    // Direction: the principal axis of the scatter.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some((c, [theta.cos(), theta.sin()]))
}

fn intersect(l1: &Line, l2: &Line) -> Option<[f64; 2]> {
    let (p, d) = l1;
    let (q, e) = l2;
    let det = d[0] * (-e[1]) - d[1] * (-e[0]);
    if det.abs() < 1e-9 {
        return None;
    }
    let (rx, ry) = (q[0] - p[0], q[1] - p[1]);
    let t = (rx * (-e[1]) - ry * (-e[0])) / det;
    Some([p[0] + d[0] * t, p[1] + d[1] * t])
}

/// Refines the 4 corners of a quad (any cyclic order); a corner whose sides
/// cannot be refined, or that would move more than 1.5 px, stays as given.
pub fn refine_corners(img: &Grey, corners: [[f64; 2]; 4]) -> [[f64; 2]; 4] {
    let centre = [
        corners.iter().map(|c| c[0]).sum::<f64>() / 4.0,
        corners.iter().map(|c| c[1]).sum::<f64>() / 4.0,
    ];
    let sides: Vec<Option<Line>> = (0..4)
        .map(|i| refine_side(img, corners[i], corners[(i + 1) % 4], centre))
        .collect();
    let mut out = corners;
    for i in 0..4 {
        // Corner i is where side i − 1 (into it) meets side i (out of it).
        let (Some(a), Some(b)) = (&sides[(i + 3) % 4], &sides[i]) else {
            continue;
        };
        if let Some(p) = intersect(a, b) {
            let shift = ((p[0] - corners[i][0]).powi(2) + (p[1] - corners[i][1]).powi(2)).sqrt();
            if shift <= MAX_SHIFT {
                out[i] = p;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A black square [x0, x1] × [y0, y1] on white, area-sampled exactly.
    fn square(w: usize, h: usize, x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<u8> {
        let cover = |a: f64, b: f64, lo: f64, hi: f64| (b.min(hi) - a.max(lo)).max(0.0);
        let mut img = vec![0u8; w * h];
        for j in 0..h {
            for i in 0..w {
                let (u, v) = (i as f64, j as f64);
                let black = cover(u - 0.5, u + 0.5, x0, x1) * cover(v - 0.5, v + 0.5, y0, y1);
                img[j * w + i] = (230.0 - 210.0 * black).round() as u8;
            }
        }
        img
    }

    #[test]
    fn grid_aligned_edges_are_found_to_a_hundredth_of_a_pixel() {
        let img = square(200, 200, 50.3, 150.7, 60.2, 140.9);
        let grey = Grey {
            pixels: &img,
            width: 200,
            height: 200,
            stride: 200,
        };
        // Start from corners 0.4 px off.
        let rough = [[50.0, 60.5], [151.0, 60.0], [150.4, 141.2], [50.6, 140.6]];
        let fine = refine_corners(&grey, rough);
        let truth = [[50.3, 60.2], [150.7, 60.2], [150.7, 140.9], [50.3, 140.9]];
        for (f, t) in fine.iter().zip(&truth) {
            let e = ((f[0] - t[0]).powi(2) + (f[1] - t[1]).powi(2)).sqrt();
            assert!(e < 0.02, "corner {f:?} vs {t:?}: {e} px");
        }
    }

    #[test]
    fn a_flat_image_leaves_the_corners_as_they_are() {
        let img = vec![128u8; 100 * 100];
        let grey = Grey {
            pixels: &img,
            width: 100,
            height: 100,
            stride: 100,
        };
        let c = [[20.0, 20.0], [80.0, 20.0], [80.0, 80.0], [20.0, 80.0]];
        assert_eq!(refine_corners(&grey, c), c, "no contrast, no change");
    }
}
