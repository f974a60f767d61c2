//! Renders what `bridge/foxglove-layout.json` shows (3D panel, Image panel,
//! the task-error plot) from a recording's `foxglove.*` and `servod.*`
//! messages, into a PNG: the picture in bridge/README.md, made without a
//! GUI. It draws the messages exactly as recorded: the arm's link bodies
//! (cylinders and joint spheres), every frame of `/servod/tf` as RGB axes, the target's points,
//! the occluder and the frustum from `/servod/scene` placed through the
//! transforms, and `/servod/camera/annotations` on the calibration's image.
//!
//! ```sh
//! cargo run -p bridge --example render_view -- run.mcap view.png [AT_S]
//! ```
//!
//! `AT_S`: seconds from the start of the recording to draw (default 1.0).

use anyhow::{anyhow, Context, Result};
use kinematics::nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use plotters::prelude::*;
use serde_json::Value;
use std::collections::BTreeMap;

/// The latest message of each topic at the chosen time, and the error plot.
struct Moment {
    latest: BTreeMap<String, Value>,
    error: Vec<(f64, f64)>,
    at_s: f64,
}

fn read(path: &str, at_s: f64) -> Result<Moment> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {path}"))?;
    let mut start = None;
    let mut latest = BTreeMap::new();
    let mut error = Vec::new();
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        if m.channel.message_encoding != "json" {
            continue;
        }
        let t0 = *start.get_or_insert(m.log_time);
        let t = (m.log_time - t0) as f64 * 1e-9;
        let v: Value = serde_json::from_slice(&m.data)?;
        if m.channel.topic == "/servod/error" {
            if let Some(e) = v["error_px"].as_f64() {
                error.push((t, e));
            }
        }
        if t <= at_s {
            latest.insert(m.channel.topic.clone(), v);
        }
    }
    Ok(Moment {
        latest,
        error,
        at_s,
    })
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(0.0)
}

fn isometry(translation: &Value, rotation: &Value) -> Isometry3<f64> {
    let r = rotation;
    Isometry3::from_parts(
        Translation3::new(
            f(&translation["x"]),
            f(&translation["y"]),
            f(&translation["z"]),
        ),
        UnitQuaternion::from_quaternion(Quaternion::new(
            f(&r["w"]),
            f(&r["x"]),
            f(&r["y"]),
            f(&r["z"]),
        )),
    )
}

/// World pose of every frame of a `foxglove.FrameTransforms` chain.
fn frames(tf: &Value) -> BTreeMap<String, Isometry3<f64>> {
    let mut world = BTreeMap::from([("world".to_string(), Isometry3::identity())]);
    for t in tf["transforms"].as_array().into_iter().flatten() {
        let parent = t["parent_frame_id"].as_str().unwrap_or("");
        if let Some(p) = world.get(parent).copied() {
            let child = t["child_frame_id"].as_str().unwrap_or("").to_string();
            world.insert(child, p * isometry(&t["translation"], &t["rotation"]));
        }
    }
    world
}

/// A fixed perspective view of the scene (like the 3D panel's camera).
struct View {
    eye_m_world: Isometry3<f64>,
    focal_px: f64,
    centre: (f64, f64),
}

impl View {
    /// Looks at the centre of `points` from the front right, above, far
    /// enough to see them all (the 3D panel's orbit camera, framed).
    fn new(w: f64, h: f64, points: &[Point3<f64>]) -> Self {
        let n = points.len().max(1) as f64;
        let centre = Point3::from(points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n);
        let radius = points
            .iter()
            .map(|p| (p - centre).norm())
            .fold(0.3, f64::max);
        let eye = centre + Vector3::new(1.0, -0.9, 0.6).normalize() * radius * 2.4;
        let look = Isometry3::look_at_rh(&eye, &centre, &Vector3::z());
        Self {
            eye_m_world: look,
            focal_px: 0.9 * h,
            centre: (w / 2.0, h / 2.0),
        }
    }

    fn project(&self, p: &Point3<f64>) -> (i32, i32) {
        let c = self.eye_m_world * p;
        let z = (-c.z).max(1e-3);
        (
            (self.centre.0 + self.focal_px * c.x / z) as i32,
            (self.centre.1 - self.focal_px * c.y / z) as i32,
        )
    }
}

fn color(c: &Value) -> RGBColor {
    let b = |k: &str| (f(&c[k]).clamp(0.0, 1.0) * 255.0) as u8;
    RGBColor(b("r"), b("g"), b("b"))
}

fn point(v: &Value) -> Point3<f64> {
    Point3::new(f(&v["x"]), f(&v["y"]), f(&v["z"]))
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn draw_3d(area: &Area, m: &Moment) -> Result<()> {
    let e = |e: DrawingAreaErrorKind<_>| anyhow!("{e:?}");
    let (w, h) = area.dim_in_pixel();
    let world = m.latest.get("/servod/tf").map(frames).unwrap_or_default();
    let origins: Vec<Point3<f64>> = world.values().map(|p| p * Point3::origin()).collect();
    let view = View::new(w as f64, h as f64, &origins);
    area.fill(&RGBColor(40, 40, 48)).map_err(e)?;
    // Grid on the floor, 2 m × 2 m, 0.2 m steps.
    for k in -5..=5 {
        let x = k as f64 * 0.2;
        let grid = RGBColor(70, 70, 90);
        for (a, b) in [
            (Point3::new(x, -1.0, 0.0), Point3::new(x, 1.0, 0.0)),
            (Point3::new(-1.0, x, 0.0), Point3::new(1.0, x, 0.0)),
        ] {
            area.draw(&PathElement::new(
                vec![view.project(&a), view.project(&b)],
                grid,
            ))
            .map_err(e)?;
        }
    }
    for pose in world.values() {
        let o = pose * Point3::origin();
        for (axis, c) in [
            (Vector3::x(), RED),
            (Vector3::y(), GREEN),
            (Vector3::z(), BLUE),
        ] {
            let tip = pose * Point3::from(axis * 0.08);
            area.draw(&PathElement::new(
                vec![view.project(&o), view.project(&tip)],
                c.stroke_width(2),
            ))
            .map_err(e)?;
        }
    }
    let entities = m
        .latest
        .get("/servod/scene")
        .map(|s| s["entities"].clone())
        .unwrap_or_default();
    for entity in entities.as_array().into_iter().flatten() {
        let Some(frame) = world.get(entity["frame_id"].as_str().unwrap_or("")) else {
            continue;
        };
        for line in entity["lines"].as_array().into_iter().flatten() {
            let pts: Vec<(i32, i32)> = line["points"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|p| view.project(&(frame * point(p))))
                .collect();
            let width = (f(&line["thickness"]) * 150.0).clamp(1.0, 8.0) as u32;
            let style = color(&line["color"]).stroke_width(width);
            if line["type"] == 2 {
                for pair in pts.chunks(2) {
                    area.draw(&PathElement::new(pair.to_vec(), style))
                        .map_err(e)?;
                }
            } else {
                area.draw(&PathElement::new(pts, style)).map_err(e)?;
            }
        }
        for c in entity["cylinders"].as_array().into_iter().flatten() {
            // The cylinder's axis is z of its pose, `size.z` long, centred.
            let axis = frame * isometry(&c["pose"]["position"], &c["pose"]["orientation"]);
            let half = f(&c["size"]["z"]) / 2.0;
            let ends = [
                view.project(&(axis * Point3::new(0.0, 0.0, -half))),
                view.project(&(axis * Point3::new(0.0, 0.0, half))),
            ];
            let width = (f(&c["size"]["x"]) * view.focal_px / 2.2).clamp(2.0, 30.0) as u32;
            area.draw(&PathElement::new(
                ends.to_vec(),
                color(&c["color"]).stroke_width(width),
            ))
            .map_err(e)?;
        }
        for s in entity["spheres"].as_array().into_iter().flatten() {
            let c = frame * point(&s["pose"]["position"]);
            let r = (f(&s["size"]["x"]) * 0.5 * view.focal_px / 2.2).clamp(2.0, 30.0) as i32;
            area.draw(&Circle::new(
                view.project(&c),
                r,
                color(&s["color"]).filled(),
            ))
            .map_err(e)?;
        }
    }
    area.draw(&Text::new(
        format!("3D: /servod/tf, /servod/scene at t = {:.2} s", m.at_s),
        (10, 10),
        ("sans-serif", 18).into_font().color(&WHITE),
    ))
    .map_err(e)?;
    Ok(())
}

fn draw_image(area: &Area, m: &Moment) -> Result<()> {
    let e = |e: DrawingAreaErrorKind<_>| anyhow!("{e:?}");
    let cal = m
        .latest
        .get("/servod/camera/calibration")
        .ok_or_else(|| anyhow!("no calibration"))?;
    let (w, h) = (f(&cal["width"]), f(&cal["height"]));
    area.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "Image: /servod/camera/annotations on /servod/camera/calibration",
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(25)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..w, h..0.0)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("u (px)")
        .y_desc("v (px)")
        .draw()
        .map_err(e)?;
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(0.0, 0.0), (w, h)],
            BLACK.filled(),
        )))
        .map_err(e)?;
    let ann = m
        .latest
        .get("/servod/camera/annotations")
        .cloned()
        .unwrap_or_default();
    for a in ann["points"].as_array().into_iter().flatten() {
        let c = color(&a["outline_color"]);
        let pts: Vec<(f64, f64)> = a["points"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|p| (f(&p["x"]), f(&p["y"])))
            .collect();
        if a["type"] == 4 {
            for pair in pts.chunks(2) {
                chart
                    .draw_series(std::iter::once(PathElement::new(pair.to_vec(), c)))
                    .map_err(e)?;
            }
        } else {
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 5, c.filled())))
                .map_err(e)?;
        }
    }
    Ok(())
}

fn draw_plot(area: &Area, m: &Moment) -> Result<()> {
    let e = |e: DrawingAreaErrorKind<_>| anyhow!("{e:?}");
    area.fill(&WHITE).map_err(e)?;
    let t_max = m.error.last().map_or(1.0, |p| p.0).max(1e-3);
    let e_max = m.error.iter().map(|p| p.1).fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption("Plot: /servod/error.error_px", ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..t_max, 0.0..e_max * 1.05)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("log time from the start (s)")
        .y_desc("RMS error (px)")
        .draw()
        .map_err(e)?;
    chart
        .draw_series(LineSeries::new(
            m.error.iter().copied(),
            BLUE.stroke_width(2),
        ))
        .map_err(e)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(m.at_s, 0.0), (m.at_s, e_max)],
            RED.stroke_width(1),
        )))
        .map_err(e)?;
    Ok(())
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let (input, output) = match (args.get(1), args.get(2)) {
        (Some(i), Some(o)) => (i.clone(), o.clone()),
        _ => return Err(anyhow!("usage: render_view RECORDING.mcap OUT.png [AT_S]")),
    };
    let at_s = args
        .get(3)
        .map_or(Ok(1.0), |s| s.parse::<f64>())
        .context("AT_S")?;
    experiments::plot::register_fonts()?;
    let m = read(&input, at_s)?;
    let root = BitMapBackend::new(&output, (1400, 720)).into_drawing_area();
    let (left, right) = root.split_horizontally(760);
    let (top, bottom) = right.split_vertically(440);
    draw_3d(&left, &m)?;
    draw_image(&top, &m)?;
    draw_plot(&bottom, &m)?;
    root.present().map_err(|e| anyhow!("{e:?}"))?;
    println!("{output}: t = {at_s} s of {input}");
    Ok(())
}
