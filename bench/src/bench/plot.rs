//! `--plot FILE.png`: the latency distributions as percentile curves (the
//! HdrHistogram plot: x = percentile on a "nines" axis, −log10(1 − p), so
//! 90 %, 99 %, 99.9 % are evenly spaced; y = latency in µs, log scale).
//!
//! Text (axes, legend) uses the DejaVu Sans that `experiments::plot`
//! embeds and registers (`register_fonts`), so no system font is needed;
//! should drawing text still fail, the plot is drawn again without text and
//! a warning says so (the colours are listed in it).

use super::stats::Named;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

/// Image size, px.
const SIZE: (u32, u32) = (1000, 640);

/// Colours of the series, in order, and their names for the no-text warning.
const COLOURS: [(RGBColor, &str); 6] = [
    (RGBColor(214, 39, 40), "red"),
    (RGBColor(31, 119, 180), "blue"),
    (RGBColor(44, 160, 44), "green"),
    (RGBColor(148, 103, 189), "purple"),
    (RGBColor(0, 0, 0), "black"),
    (RGBColor(255, 127, 14), "orange"),
];

/// Points (nines, µs) of a histogram's percentile curve.
pub fn percentile_curve(h: &hdrhistogram::Histogram<u64>) -> Vec<(f64, f64)> {
    let total = h.len();
    if total == 0 {
        return Vec::new();
    }
    let x_last = (total as f64).log10();
    let mut cumulative = 0u64;
    let mut points = Vec::new();
    for v in h.iter_recorded() {
        let y = (v.value_iterated_to().max(1)) as f64 / 1e3;
        let x_from = nines(cumulative, total, x_last);
        cumulative += v.count_at_value();
        let x_to = nines(cumulative, total, x_last);
        points.push((x_from, y));
        points.push((x_to, y));
    }
    points
}

/// The percentile at `x` nines, with as many decimals as it needs
/// (0 → "0%", 2 → "99%", 4 → "99.99%").
pub fn nines_label(x: f64) -> String {
    let decimals = (x.round().max(0.0) as usize).saturating_sub(2);
    format!("{:.*}%", decimals, 100.0 * (1.0 - 10f64.powf(-x)))
}

/// −log10(1 − k/n), capped at `x_last` for k = n.
fn nines(k: u64, n: u64, x_last: f64) -> f64 {
    if k >= n {
        x_last
    } else {
        (-(1.0 - k as f64 / n as f64).log10()).min(x_last)
    }
}

/// Draws the curves into `path` (PNG). Returns a warning when the text had
/// to be left out.
pub fn draw(path: &Path, title: &str, series: &[Named<'_>]) -> Result<Option<String>> {
    let with_text = experiments::plot::register_fonts()
        .map_err(|e| e.to_string())
        .and_then(|()| draw_with(path, title, series, true));
    match with_text {
        Ok(()) => Ok(None),
        Err(first) => {
            draw_with(path, title, series, false)
                .map_err(|e| anyhow!("--plot {}: {e} (with text: {first})", path.display()))?;
            let legend: Vec<String> = series
                .iter()
                .zip(COLOURS.iter().cycle())
                .map(|(s, (_, c))| format!("{c} = {}", s.label))
                .collect();
            Ok(Some(format!(
                "--plot: no font could be loaded ({first}); {} drawn without text: {}; x = percentile on a nines axis (0, 90, 99, 99.9 %), y = latency µs (log). Install fonts (e.g. fonts-dejavu-core) for labels",
                path.display(),
                legend.join(", ")
            )))
        }
    }
}

fn draw_with(path: &Path, title: &str, series: &[Named<'_>], text: bool) -> Result<(), String> {
    let curves: Vec<Vec<(f64, f64)>> = series.iter().map(|s| percentile_curve(s.hist)).collect();
    let all = curves.iter().flatten();
    let x_max = all.clone().map(|p| p.0).fold(1.0f64, f64::max).ceil();
    let y_min = all.clone().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let y_max = all.map(|p| p.1).fold(0.0f64, f64::max);
    let (y_min, y_max) = if y_min.is_finite() && y_max > 0.0 {
        (y_min.max(0.01) * 0.8, y_max * 1.25)
    } else {
        (0.1, 10_000.0)
    };
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(20);
    if text {
        builder
            .caption(title, (experiments::plot::FONT, 22))
            .x_label_area_size(45)
            .y_label_area_size(70);
    } else {
        builder.x_label_area_size(10).y_label_area_size(10);
    }
    let mut chart = builder
        .build_cartesian_2d(0.0..x_max, (y_min..y_max).log_scale())
        .map_err(|e| e.to_string())?;
    if text {
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("latency (µs)")
            .x_labels(x_max as usize + 1)
            .x_label_formatter(&|x| nines_label(*x))
            .y_label_formatter(&|y| format!("{y}"))
            .draw()
            .map_err(|e| e.to_string())?;
    } else {
        // No mesh (its axes measure text): gridlines at each nine instead.
        for k in 1..(x_max as usize) {
            let x = k as f64;
            chart
                .draw_series(LineSeries::new(
                    [(x, y_min), (x, y_max)],
                    &RGBColor(200, 200, 200),
                ))
                .map_err(|e| e.to_string())?;
        }
    }
    for ((s, curve), (colour, _)) in series.iter().zip(&curves).zip(COLOURS.iter().cycle()) {
        let style = ShapeStyle::from(colour).stroke_width(2);
        let drawn = chart
            .draw_series(LineSeries::new(curve.iter().copied(), style))
            .map_err(|e| e.to_string())?;
        if text {
            let colour = *colour;
            drawn.label(s.label).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_percentile_curve_rises_and_ends_at_the_maximum() {
        let mut h = super::super::stats::histogram();
        for v in 1..=1_000u64 {
            h.record(v * 1_000).expect("in range");
        }
        let c = percentile_curve(&h);
        assert!(
            c.windows(2).all(|w| w[0].0 <= w[1].0 && w[0].1 <= w[1].1),
            "monotone"
        );
        let last = c.last().expect("points");
        assert!(
            (last.0 - 3.0).abs() < 1e-9,
            "1000 values reach 3 nines, got {}",
            last.0
        );
        assert!(
            (last.1 - 1000.0).abs() < 1.0,
            "ends at 1000 µs, got {}",
            last.1
        );
    }

    #[test]
    fn the_nines_axis_is_labelled_in_percent() {
        let labels: Vec<String> = (0..=5).map(|k| nines_label(k as f64)).collect();
        assert_eq!(
            labels,
            ["0%", "90%", "99%", "99.9%", "99.99%", "99.999%"],
            "one label per nine"
        );
    }

    #[test]
    fn a_plot_file_is_written() {
        let mut h = super::super::stats::histogram();
        for v in 1..=500u64 {
            h.record(v * 3_000).expect("in range");
        }
        let path =
            std::env::temp_dir().join(format!("servoctl-plot-test-{}.png", std::process::id()));
        let warning = draw(
            &path,
            "test",
            &[Named {
                name: "x",
                label: "x",
                hist: &h,
            }],
        )
        .expect("draws, with or without text");
        let bytes = std::fs::read(&path).expect("the file exists");
        assert_eq!(&bytes[1..4], b"PNG", "a PNG file (warning: {warning:?})");
        let _ = std::fs::remove_file(&path);
    }
}
