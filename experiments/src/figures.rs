//! The scenarios' figures: multi-panel PNG line plots (plotters) in the
//! style of the papers' figures — several signals against time (or
//! iteration) per panel, dotted reference lines for limits and thresholds,
//! and x–y panels for trajectories (joint space, image, the 2-D robot).
//!
//! `save` draws a grid of `Panel`s into one small PNG (480 × 280 px per
//! panel; line art compresses to tens of kB). It extends `crate::plot`
//! (stacked single-column charts) with grids, vertical reference segments
//! and fixed axes, and uses its embedded fonts (`plot::register_fonts`).

use crate::plot::range;
use crate::report::{Report, Table};
use anyhow::Context;
use plotters::prelude::*;
use std::path::Path;

/// One curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Dashed (reference curves, alternative runs).
    pub dashed: bool,
    /// Index into the palette (None: the series' position).
    pub color: Option<usize>,
}

impl Series {
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            x,
            y,
            dashed: false,
            color: None,
        }
    }

    /// Column `y` of a run's table against its time column `t_s`.
    pub fn over_time(label: impl Into<String>, t: &Table, y: &str) -> Self {
        Self::new(label, t.column("t_s"), t.column(y))
    }

    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    pub fn color(mut self, c: usize) -> Self {
        self.color = Some(c);
        self
    }
}

/// One plot of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Horizontal dotted reference lines (limits, thresholds).
    pub hlines: Vec<f64>,
    /// Vertical dotted reference lines (walls…), as (x, y_from, y_to); NaN ends span the panel.
    pub vlines: Vec<(f64, f64, f64)>,
    /// Fixed y range (None: fit the data and the reference lines).
    pub y_range: Option<(f64, f64)>,
    /// Fixed x range.
    pub x_range: Option<(f64, f64)>,
    /// Show a legend.
    pub legend: bool,
}

impl Panel {
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            legend: true,
            ..Self::default()
        }
    }

    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    pub fn hline(mut self, y: f64) -> Self {
        self.hlines.push(y);
        self
    }

    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }
}

/// Points drawn per curve, at most (longer series are decimated).
pub const MAX_POINTS: usize = 400;

/// Colours close to the papers' (red, blue, green, magenta, cyan, orange, black).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(220, 30, 30),
    RGBColor(30, 60, 220),
    RGBColor(20, 150, 40),
    RGBColor(200, 30, 200),
    RGBColor(0, 170, 190),
    RGBColor(230, 140, 0),
    RGBColor(0, 0, 0),
    RGBColor(120, 120, 120),
];

/// Draws `panels` on a grid of `cols` columns into a PNG at `path`.
pub fn save(
    path: &Path,
    panels: &[Panel],
    cols: usize,
    panel_w: u32,
    panel_h: u32,
) -> anyhow::Result<()> {
    crate::plot::register_fonts()?;
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let size = (panel_w * cols as u32, panel_h * rows as u32);
    {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
        let areas = root.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            draw_panel(panel, area).with_context(|| format!("panel {:?}", panel.title))?;
        }
        root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    Ok(())
}

fn draw_panel(
    p: &Panel,
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
) -> anyhow::Result<()> {
    let err = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("{e:?}");
    let x = p
        .x_range
        .unwrap_or_else(|| range(p.series.iter().flat_map(|s| s.x.iter().copied())));
    let y = p.y_range.unwrap_or_else(|| {
        range(
            p.series
                .iter()
                .flat_map(|s| s.y.iter().copied())
                .chain(p.hlines.iter().copied()),
        )
    });
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style(("sans-serif", 12))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    let grey = RGBColor(90, 90, 90);
    for &h in &p.hlines {
        let pts: Vec<(f64, f64)> = (0..=40)
            .filter(|k| k % 2 == 0)
            .flat_map(|k| {
                let a = x.0 + (x.1 - x.0) * k as f64 / 40.0;
                let b = x.0 + (x.1 - x.0) * (k + 1) as f64 / 40.0;
                [(a, h), (b, h)]
            })
            .collect();
        for seg in pts.chunks(2) {
            chart
                .draw_series(LineSeries::new(seg.to_vec(), grey.stroke_width(1)))
                .map_err(err)?;
        }
    }
    for &(vx, y_from, y_to) in &p.vlines {
        let a = if y_from.is_finite() { y_from } else { y.0 };
        let b = if y_to.is_finite() { y_to } else { y.1 };
        chart
            .draw_series(LineSeries::new(
                vec![(vx, a), (vx, b)],
                BLACK.stroke_width(3),
            ))
            .map_err(err)?;
    }
    for (k, s) in p.series.iter().enumerate() {
        let color = PALETTE[s.color.unwrap_or(k) % PALETTE.len()];
        // At most MAX_POINTS points per curve: the figures stay small.
        let stride = s.x.len().div_ceil(MAX_POINTS).max(1);
        let pts: Vec<(f64, f64)> =
            s.x.iter()
                .zip(&s.y)
                .step_by(stride)
                .chain(s.x.last().zip(s.y.last()))
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .map(|(a, b)| (*a, *b))
                .collect();
        let style = color.stroke_width(2);
        let anno = if s.dashed {
            let dashes: Vec<Vec<(f64, f64)>> =
                pts.chunks(6).step_by(2).map(|c| c.to_vec()).collect();
            let mut last = None;
            for d in dashes {
                last = Some(chart.draw_series(LineSeries::new(d, style)).map_err(err)?);
            }
            last
        } else {
            Some(
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(err)?,
            )
        };
        if p.legend && !s.label.is_empty() {
            if let Some(a) = anno {
                a.label(s.label.as_str()).legend(move |(lx, ly)| {
                    PathElement::new(vec![(lx, ly), (lx + 16, ly)], color.stroke_width(2))
                });
            }
        }
    }
    if p.legend && p.series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 11))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// Series of `y` columns against `x` of a table.
pub fn series_of(t: &Table, x: &str, ys: &[(&str, &str)]) -> Vec<Series> {
    let xs = t.column(x);
    ys.iter()
        .map(|(col, label)| Series::new(*label, xs.clone(), t.column(col)))
        .collect()
}

/// Writes a figure and records it in the report.
pub fn save_into(
    report: &mut Report,
    dir: &Path,
    file: &str,
    caption: &str,
    panels: &[Panel],
    cols: usize,
) -> anyhow::Result<()> {
    save(&dir.join(file), panels, cols, 480, 280)?;
    report.figure(file, caption);
    Ok(())
}
