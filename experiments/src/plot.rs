//! Small PNG line plots (plotters, bitmap backend) for tests and experiments.
//!
//! ```no_run
//! use experiments::plot::{self, Series};
//! let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
//! let up = Series::new("t²", t.iter().map(|&x| (x, x * x)).collect());
//! let down = Series::new("1 − t", t.iter().map(|&x| (x, 1.0 - x)).collect()).dashed();
//! plot::lines("out/demo.png".as_ref(), "demo", "t (s)", "value", &[up, down]).unwrap();
//! ```
//!
//! - [`lines`]: one chart; [`panels`]: several charts stacked vertically in one
//!   PNG (shared width), each with its own title, axes and legend.
//! - Series colours come from [`PALETTE`] by position unless set; dashed
//!   series are for references or a second run of the same signal.
//! - [`Panel::guide`] draws a thin grey horizontal line (limits, thresholds).
//! - Text uses DejaVu Sans, embedded from `experiments/assets/` and
//!   registered as the `"sans-serif"` family by [`register_fonts`] (every
//!   function here calls it): no system font library is needed, and the same
//!   data gives the same PNG bytes on every machine, so figures can be
//!   committed. Other code drawing text with plotters calls
//!   [`register_fonts`] once before drawing.
//! - Parent folders of the output are created; non-finite points are skipped.

use anyhow::Context;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::OnceLock;

/// DejaVu Sans (license: `experiments/assets/LICENSE-DejaVu.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The font family every chart uses.
pub const FONT: &str = "sans-serif";

/// Distinct line colours, used in order.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(0, 0, 0),
];

/// Registers the embedded DejaVu Sans as [`FONT`] (all styles fall back to it).
/// Idempotent and thread-safe.
pub fn register_fonts() -> anyhow::Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        [FONT, "serif", "monospace"]
            .iter()
            .all(|f| plotters::style::register_font(f, FontStyle::Normal, DEJAVU_SANS).is_ok())
    });
    anyhow::ensure!(ok, "the embedded DejaVu Sans font could not be parsed");
    Ok(())
}

/// One curve: (x, y) points in drawing order.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// None: `PALETTE[position in the chart]`.
    pub color: Option<RGBColor>,
    pub dashed: bool,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            color: None,
            dashed: false,
        }
    }

    pub fn color(mut self, c: RGBColor) -> Self {
        self.color = Some(c);
        self
    }

    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Fixed x range; None: fit the data (5 % margin). A wider range leaves
    /// room for the legend, drawn in the upper right corner.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; None: fit the data and the guides (5 % margin).
    pub y_range: Option<(f64, f64)>,
    /// Horizontal grey reference lines at these y.
    pub guides: Vec<f64>,
}

impl Panel {
    pub fn new(title: &str, x_label: &str, y_label: &str, series: Vec<Series>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series,
            ..Self::default()
        }
    }

    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }

    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    pub fn guide(mut self, y: f64) -> Self {
        self.guides.push(y);
        self
    }
}

/// Width of every figure, and height of one chart, pixels.
pub const WIDTH_PX: u32 = 900;
pub const PANEL_HEIGHT_PX: u32 = 420;

/// One chart into a PNG at `path`.
pub fn lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> anyhow::Result<()> {
    panels(
        path,
        &[Panel::new(title, x_label, y_label, series.to_vec())],
    )
}

/// Charts stacked vertically into one PNG at `path`.
pub fn panels(path: &Path, charts: &[Panel]) -> anyhow::Result<()> {
    register_fonts()?;
    anyhow::ensure!(
        !charts.is_empty(),
        "nothing to plot into {}",
        path.display()
    );
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let height = PANEL_HEIGHT_PX * charts.len() as u32;
    let root = BitMapBackend::new(path, (WIDTH_PX, height)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error)?;
    for (chart, area) in charts.iter().zip(root.split_evenly((charts.len(), 1))) {
        draw(chart, &area).with_context(|| format!("chart {:?}", chart.title))?;
    }
    root.present()
        .map_err(draw_error)
        .with_context(|| format!("writing {}", path.display()))
}

fn draw_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow::anyhow!("plotters: {e}")
}

/// (min, max) of the finite values, widened when flat, with a 5 % margin;
/// (0, 1) when there is none.
pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

fn draw(
    p: &Panel,
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
) -> anyhow::Result<()> {
    let finite = |s: &Series| -> Vec<(f64, f64)> {
        s.points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect()
    };
    let x = p
        .x_range
        .unwrap_or_else(|| range(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0))));
    let y = p.y_range.unwrap_or_else(|| {
        range(
            p.series
                .iter()
                .flat_map(|s| s.points.iter().map(|q| q.1))
                .chain(p.guides.iter().copied()),
        )
    });
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(draw_error)?;
    for &g in &p.guides {
        chart
            .draw_series(LineSeries::new(
                [(x.0, g), (x.1, g)],
                RGBColor(150, 150, 150).stroke_width(1),
            ))
            .map_err(draw_error)?;
    }
    for (k, s) in p.series.iter().enumerate() {
        let color = s.color.unwrap_or(PALETTE[k % PALETTE.len()]);
        let style = color.stroke_width(2);
        let pts = finite(s);
        let anno = if s.dashed {
            chart.draw_series(DashedLineSeries::new(pts, 8, 5, style))
        } else {
            chart.draw_series(LineSeries::new(pts, style))
        }
        .map_err(draw_error)?;
        if !s.label.is_empty() {
            let dashed = s.dashed;
            anno.label(s.label.as_str()).legend(move |(lx, ly)| {
                let end = if dashed { lx + 10 } else { lx + 22 };
                PathElement::new(vec![(lx, ly), (end, ly)], style)
            });
        }
    }
    if p.series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(draw_error)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo(dir: &Path, name: &str) -> std::path::PathBuf {
        let path = dir.join(name);
        let a = Series::new(
            "sin",
            (0..200)
                .map(|k| (k as f64 * 0.05, (k as f64 * 0.05).sin()))
                .collect(),
        );
        let b = Series::new(
            "cos",
            (0..200)
                .map(|k| (k as f64 * 0.05, (k as f64 * 0.05).cos()))
                .collect(),
        )
        .dashed();
        let bottom = Panel::new("two", "t (s)", "y", vec![a.clone()])
            .y_range(-1.5, 1.5)
            .guide(1.0);
        panels(
            &path,
            &[Panel::new("one", "t (s)", "y", vec![a, b]), bottom],
        )
        .unwrap();
        path
    }

    #[test]
    fn a_figure_is_a_png_of_the_documented_size_and_the_same_bytes_every_time() {
        let dir = std::env::temp_dir().join(format!("experiments-plot-{}", std::process::id()));
        let first = std::fs::read(demo(&dir.join("a/b"), "x.png")).unwrap();
        let second = std::fs::read(demo(&dir, "y.png")).unwrap();
        assert_eq!(
            &first[..8],
            b"\x89PNG\r\n\x1a\n",
            "the file starts with the PNG signature"
        );
        // IHDR: width and height, big-endian, at bytes 16..24.
        let w = u32::from_be_bytes(first[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(first[20..24].try_into().unwrap());
        assert_eq!(
            (w, h),
            (WIDTH_PX, 2 * PANEL_HEIGHT_PX),
            "two stacked charts"
        );
        assert!(first == second, "the same data gives the same bytes");
        assert!(
            first.len() < 200_000,
            "a line plot stays small ({} bytes)",
            first.len()
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_empty_figure_is_an_error_not_a_blank_file() {
        let path =
            std::env::temp_dir().join(format!("experiments-plot-empty-{}.png", std::process::id()));
        let err = panels(&path, &[]).unwrap_err();
        assert!(
            err.to_string().contains("nothing to plot"),
            "message: {err}"
        );
        assert!(!path.exists(), "no file is written");
    }
}
