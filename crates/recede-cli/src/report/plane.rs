//! The plane with equal axis scales, shared by the [path figure](super::figures::path) and
//! the [animation](super::animation): the view, its static elements (goal with its heading,
//! landmarks, obstacles with their keep-out circle, the tracking reference) and the robot's
//! body (a disc, or a car: [`draw_body`]).

use std::f64::consts::PI;

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use super::common::{self, palette, Chart, DrawError, Glyph, LegendEntry, Scale};
use super::{ReportContext, ReportError, RobotShape};

/// Margins and label areas of a plane chart, px.
pub(crate) const MARGIN_TOP: u32 = 8;
pub(crate) const MARGIN_BOTTOM: u32 = 4;
pub(crate) const MARGIN_LEFT: u32 = 10;
pub(crate) const MARGIN_RIGHT: u32 = 30;
pub(crate) const X_LABEL_AREA: u32 = 60;
pub(crate) const Y_LABEL_AREA: u32 = common::Y_LABEL_AREA;

/// Where the plot of a plane figure sits in its image, and which data it shows; the axes
/// have equal scales.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotGeometry {
    /// Image size `(width, height)`, px.
    pub size: (u32, u32),
    /// Pixel columns of the plot area, `left..right` (exclusive).
    pub x_pixels: (i32, i32),
    /// Pixel rows of the plot area, `top..bottom` (exclusive).
    pub y_pixels: (i32, i32),
    /// Data range shown along x, m.
    pub x_range: (f64, f64),
    /// Data range shown along y, m.
    pub y_range: (f64, f64),
}

impl PlotGeometry {
    /// The pixel `(column, row)` that shows the point `(x, y)` (to within a pixel).
    pub fn to_pixel(&self, x: f64, y: f64) -> (i32, i32) {
        let fx = (x - self.x_range.0) / (self.x_range.1 - self.x_range.0);
        let fy = (y - self.y_range.0) / (self.y_range.1 - self.y_range.0);
        let w = f64::from(self.x_pixels.1 - self.x_pixels.0);
        let h = f64::from(self.y_pixels.1 - self.y_pixels.0);
        (
            self.x_pixels.0 + (fx * w).round() as i32,
            self.y_pixels.1 - (fy * h).round() as i32,
        )
    }

    /// Pixels per metre (the same along both axes).
    pub fn scale(&self) -> f64 {
        f64::from(self.x_pixels.1 - self.x_pixels.0) / (self.x_range.1 - self.x_range.0)
    }
}

/// The robot's radius for drawing, m: half its diameter, or a small default.
pub(crate) fn robot_radius(ctx: &ReportContext, span: f64) -> f64 {
    if ctx.robot_diameter.is_finite() && ctx.robot_diameter > 0.0 {
        ctx.robot_diameter / 2.0
    } else {
        0.02 * span.max(1e-3)
    }
}

/// How far the robot's body reaches from its pose, m: its radius, or for a car 1.25
/// wheelbases (its front bumper).
pub(crate) fn body_reach(ctx: &ReportContext, span: f64) -> f64 {
    let r = robot_radius(ctx, span);
    match ctx.shape {
        RobotShape::Car { wheelbase, .. } if wheelbase.is_finite() && wheelbase > 0.0 => {
            r.max(1.25 * wheelbase)
        }
        _ => r,
    }
}

/// The bounding box of what a plane figure shows (without padding): paths, start, goal,
/// sensor, obstacles, reference; with `predicted`, the MPC's horizons too, but never more
/// than half the other content's size beyond it (a wild plan must not shrink the rest).
pub(crate) fn content_box(
    ctx: &ReportContext,
    steps: &[StepRecord],
    predicted: bool,
) -> ((f64, f64), (f64, f64)) {
    let mut xs: Vec<f64> = vec![ctx.goal[0]];
    let mut ys: Vec<f64> = vec![ctx.goal[1]];
    for l in &ctx.landmarks {
        xs.push(l[0]);
        ys.push(l[1]);
    }
    for s in steps {
        let (t, e) = (ctx.xy(&s.truth), ctx.xy(&s.estimate));
        xs.extend([t.0, e.0]);
        ys.extend([t.1, e.1]);
    }
    for o in &ctx.obstacles {
        let r = o.diameter.abs() / 2.0;
        xs.extend([o.x - r, o.x + r]);
        ys.extend([o.y - r, o.y + r]);
    }
    for p in &ctx.reference_path {
        xs.push(p[0]);
        ys.push(p[1]);
    }
    let bound = |v: &[f64]| {
        let f = v.iter().copied().filter(|x| x.is_finite());
        let lo = f.clone().fold(f64::INFINITY, f64::min);
        let hi = f.fold(f64::NEG_INFINITY, f64::max);
        if lo.is_finite() {
            (lo, hi)
        } else {
            (0.0, 1.0)
        }
    };
    let (mut xb, mut yb) = (bound(&xs), bound(&ys));
    if predicted {
        let span = (xb.1 - xb.0).max(yb.1 - yb.0).max(1e-3);
        let lim_x = (xb.0 - 0.5 * span, xb.1 + 0.5 * span);
        let lim_y = (yb.0 - 0.5 * span, yb.1 + 0.5 * span);
        for s in steps {
            for p in s.predicted.iter().map(|p| ctx.xy(p)) {
                let p = [p.0, p.1];
                if p[0].is_finite() && p[1].is_finite() {
                    xb = (xb.0.min(p[0].max(lim_x.0)), xb.1.max(p[0].min(lim_x.1)));
                    yb = (yb.0.min(p[1].max(lim_y.0)), yb.1.max(p[1].min(lim_y.1)));
                }
            }
        }
    }
    (xb, yb)
}

/// Pads the content box, then widens one axis so that both have the same scale on a plot
/// area of `pw` x `ph` pixels.
pub(crate) fn equal_aspect(
    (xb, yb): ((f64, f64), (f64, f64)),
    pad: f64,
    (pw, ph): (u32, u32),
) -> ((f64, f64), (f64, f64)) {
    let span = (xb.1 - xb.0).max(yb.1 - yb.0).max(0.5);
    let m = pad * span + pad.min(0.05);
    let (mut x0, mut x1) = (xb.0 - m, xb.1 + m);
    let (mut y0, mut y1) = (yb.0 - m, yb.1 + m);
    let sx = f64::from(pw) / (x1 - x0);
    let sy = f64::from(ph) / (y1 - y0);
    if sx > sy {
        let want = f64::from(pw) / sy;
        let c = 0.5 * (x0 + x1);
        x0 = c - want / 2.0;
        x1 = c + want / 2.0;
    } else {
        let want = f64::from(ph) / sx;
        let c = 0.5 * (y0 + y1);
        y0 = c - want / 2.0;
        y1 = c + want / 2.0;
    }
    ((x0, x1), (y0, y1))
}

/// The plot-area height for a content box drawn `pw` px wide, clamped.
pub(crate) fn plot_height(
    (xb, yb): ((f64, f64), (f64, f64)),
    pad: f64,
    pw: u32,
    (min_h, max_h): (u32, u32),
) -> u32 {
    let span = (xb.1 - xb.0).max(yb.1 - yb.0).max(0.5);
    let m = 2.0 * (pad * span + pad.min(0.05));
    let ratio = (yb.1 - yb.0 + m) / (xb.1 - xb.0 + m);
    ((f64::from(pw) * ratio).round() as u32).clamp(min_h, max_h)
}

/// Builds a plane chart (no mesh drawn yet) on `area`, with equal scales around `content`.
pub(crate) fn plane_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    content: ((f64, f64), (f64, f64)),
    pad: f64,
    s: Scale,
) -> Result<Chart<'a, DB>, DrawError> {
    let mut builder = ChartBuilder::on(area);
    builder
        .margin_top(s.u(MARGIN_TOP))
        .margin_bottom(s.u(MARGIN_BOTTOM))
        .margin_left(s.u(MARGIN_LEFT))
        .margin_right(s.u(MARGIN_RIGHT))
        .x_label_area_size(s.u(X_LABEL_AREA))
        .y_label_area_size(s.u(Y_LABEL_AREA));
    let probe = builder.build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
    let dims = probe.plotting_area().dim_in_pixel();
    let content = (common::sane_range(content.0), common::sane_range(content.1));
    let (xr, yr) = equal_aspect(content, pad, dims);
    let (xr, yr) = (common::sane_range(xr), common::sane_range(yr));
    Ok(builder.build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?)
}

/// The geometry of a built plane chart.
pub(crate) fn chart_geometry<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    size: (u32, u32),
) -> PlotGeometry {
    let (xp, yp) = chart.plotting_area().get_pixel_range();
    let xr = chart.x_range();
    let yr = chart.y_range();
    PlotGeometry {
        size,
        x_pixels: (xp.start, xp.end),
        y_pixels: (yp.start, yp.end),
        x_range: (xr.start, xr.end),
        y_range: (yr.start, yr.end),
    }
}

/// A circle as a closed polygon in data coordinates.
pub(crate) fn circle_points(c: (f64, f64), r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|k| {
            let a = 2.0 * PI * k as f64 / n as f64;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

/// The legend entries of the plane's static elements present in this scenario.
pub(crate) fn scene_legend(ctx: &ReportContext) -> Vec<LegendEntry> {
    let mut e = vec![];
    if !ctx.reference_path.is_empty() {
        e.push(LegendEntry::new(
            Glyph::Line {
                color: palette::NEUTRAL,
                width: 2,
                dashed: true,
            },
            "reference",
        ));
    }
    if !ctx.landmarks.is_empty() {
        let label = if ctx.landmarks.len() == 1 {
            "sensor"
        } else {
            "landmarks"
        };
        e.push(LegendEntry::new(
            Glyph::Triangle {
                color: palette::INK,
            },
            label,
        ));
    }
    e.push(LegendEntry::new(
        Glyph::Cross {
            color: palette::ALERT,
        },
        "goal",
    ));
    if !ctx.obstacles.is_empty() {
        e.push(LegendEntry::new(
            Glyph::Patch {
                fill: palette::OBSTACLE,
                edge: palette::OBSTACLE_EDGE,
            },
            "obstacle",
        ));
        e.push(LegendEntry::new(
            Glyph::Line {
                color: palette::OBSTACLE_EDGE,
                width: 1,
                dashed: true,
            },
            "keep-out (robot + obstacle)",
        ));
    }
    e
}

/// Draws the plane's mesh and its static elements: obstacles, reference, landmarks, goal.
pub(crate) fn draw_scene<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    ctx: &ReportContext,
    s: Scale,
) -> Result<(), DrawError> {
    let fmt = |v: &f64| common::fmt_sig(*v, 4);
    common::style_mesh(chart, Some("x (m)"), "y (m)", s, &fmt, 10)?;
    let xr = chart.x_range();
    let yr = chart.y_range();
    let view = ((xr.start, xr.end), (yr.start, yr.end));
    let span = (xr.end - xr.start).max(yr.end - yr.start);
    let robot_r = robot_radius(ctx, span);
    for o in &ctx.obstacles {
        if !(o.x.is_finite() && o.y.is_finite() && o.diameter.is_finite()) {
            continue;
        }
        let body = circle_points((o.x, o.y), o.diameter.abs() / 2.0, 72);
        if body.iter().all(|p| inside(*p, view)) {
            chart.draw_series(std::iter::once(Polygon::new(
                body.clone(),
                palette::OBSTACLE.filled(),
            )))?;
        }
        common::lines(
            chart,
            common::clip_polyline(&body, view.0, view.1),
            palette::OBSTACLE_EDGE.stroke_width(s.u(2)),
        )?;
        let keep_out = circle_points((o.x, o.y), o.diameter.abs() / 2.0 + robot_r, 96);
        common::dashed_lines(
            chart,
            common::clip_polyline(&keep_out, view.0, view.1),
            palette::OBSTACLE_EDGE.stroke_width(s.u(1)),
            s,
        )?;
    }
    if !ctx.reference_path.is_empty() {
        let pts: Vec<(f64, f64)> = ctx.reference_path.iter().map(|p| (p[0], p[1])).collect();
        for run in common::finite_runs(pts, None) {
            common::dashed_lines(
                chart,
                common::clip_polyline(&run, view.0, view.1),
                palette::NEUTRAL.stroke_width(s.u(2)),
                s,
            )?;
        }
    }
    let area = chart.plotting_area().strip_coord_spec();
    let base = area.get_base_pixel();
    for l in &ctx.landmarks {
        let l = (l[0], l[1]);
        if l.0.is_finite() && l.1.is_finite() && inside(l, view) {
            let p = chart.backend_coord(&l);
            common::draw_triangle_px(&area, (p.0 - base.0, p.1 - base.1), 9, palette::INK, s)?;
        }
    }
    let g = (ctx.goal[0], ctx.goal[1]);
    if g.0.is_finite() && g.1.is_finite() && inside(g, view) {
        if ctx.goal[2].is_finite() {
            let tip = (
                g.0 + 2.0 * robot_r * ctx.goal[2].cos(),
                g.1 + 2.0 * robot_r * ctx.goal[2].sin(),
            );
            common::lines(
                chart,
                common::clip_polyline(&[g, tip], view.0, view.1),
                palette::ALERT.stroke_width(s.u(2)),
            )?;
        }
        let gp = chart.backend_coord(&g);
        common::draw_cross_px(&area, (gp.0 - base.0, gp.1 - base.1), 8, palette::ALERT, s)?;
    }
    Ok(())
}

/// Whether `p` lies in the view box.
pub(crate) fn inside(p: (f64, f64), ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64))) -> bool {
    p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1
}

/// Draws the robot as a circle of its diameter at `pose`, with a heading mark.
pub(crate) fn draw_robot<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pose: [f64; 3],
    radius: f64,
    fill: Option<RGBColor>,
    edge: RGBColor,
    s: Scale,
) -> Result<(), DrawError> {
    if !(pose[0].is_finite() && pose[1].is_finite()) {
        return Ok(());
    }
    let xr = chart.x_range();
    let yr = chart.y_range();
    let view = ((xr.start, xr.end), (yr.start, yr.end));
    let c = (pose[0], pose[1]);
    let body = circle_points(c, radius, 48);
    if let Some(f) = fill {
        if body.iter().all(|p| inside(*p, view)) {
            chart.draw_series(std::iter::once(Polygon::new(body.clone(), f.filled())))?;
        }
    }
    common::lines(
        chart,
        common::clip_polyline(&body, view.0, view.1),
        edge.stroke_width(s.u(2)),
    )?;
    if pose[2].is_finite() {
        let tip = (c.0 + radius * pose[2].cos(), c.1 + radius * pose[2].sin());
        common::lines(
            chart,
            common::clip_polyline(&[c, tip], view.0, view.1),
            edge.stroke_width(s.u(3)),
        )?;
    }
    Ok(())
}

/// Measures the legend's height for `entries` on a strip `width` px wide.
pub(crate) fn measure_legend(entries: &[LegendEntry], width: u32) -> Result<u32, ReportError> {
    common::ensure_font()?;
    Ok(common::legend_height(entries, width))
}

/// Padding of the plane's content, as a fraction of its larger side.
pub(crate) const PAD: f64 = 0.06;

/// Draws the robot's body at the planar pose of `state`: the disc of
/// [`draw_robot`] for [`RobotShape::Unicycle`], a car for [`RobotShape::Car`].
pub(crate) fn draw_body<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    ctx: &ReportContext,
    state: &[f64],
    radius: f64,
    fill: Option<RGBColor>,
    edge: RGBColor,
    s: Scale,
) -> Result<(), DrawError> {
    let pose = ctx.planar(state);
    match ctx.shape {
        RobotShape::Unicycle => draw_robot(chart, pose, radius, fill, edge, s),
        RobotShape::Car { wheelbase, steer } => {
            let steer = steer
                .and_then(|i| state.get(i).copied())
                .filter(|d| d.is_finite())
                .unwrap_or(0.0);
            draw_car(chart, pose, wheelbase, 2.0 * radius, steer, (fill, edge), s)
        }
    }
}

/// A car's body outline (closed) and its wheels as segments.
pub(crate) type CarOutline = (Vec<(f64, f64)>, Vec<[(f64, f64); 2]>);

/// The corners of a car's body and its four wheels (rear axle at the pose): a body from
/// `-0.25 L` to `1.25 L` along the heading, `width` wide, wheels `0.4 L` long, the front ones
/// turned by `steer`.
pub(crate) fn car_outline(pose: [f64; 3], wheelbase: f64, width: f64, steer: f64) -> CarOutline {
    let h = if pose[2].is_finite() { pose[2] } else { 0.0 };
    let (c, sn) = (h.cos(), h.sin());
    let at = |a: f64, b: f64| (pose[0] + a * c - b * sn, pose[1] + a * sn + b * c);
    let l = wheelbase;
    let w = width / 2.0;
    let body = vec![
        at(-0.25 * l, -w),
        at(1.25 * l, -w),
        at(1.25 * l, w),
        at(-0.25 * l, w),
        at(-0.25 * l, -w),
    ];
    let half = 0.2 * l;
    let mut wheels = vec![];
    for (a, turn) in [(0.0, 0.0), (l, steer)] {
        for b in [-w, w] {
            let centre = at(a, b);
            let (dc, ds) = ((h + turn).cos() * half, (h + turn).sin() * half);
            wheels.push([
                (centre.0 - dc, centre.1 - ds),
                (centre.0 + dc, centre.1 + ds),
            ]);
        }
    }
    (body, wheels)
}

/// Draws a car (see [`car_outline`]) with a heading mark from the rear axle.
fn draw_car<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pose: [f64; 3],
    wheelbase: f64,
    width: f64,
    steer: f64,
    (fill, edge): (Option<RGBColor>, RGBColor),
    s: Scale,
) -> Result<(), DrawError> {
    if !(pose[0].is_finite() && pose[1].is_finite()) {
        return Ok(());
    }
    let l = if wheelbase.is_finite() && wheelbase > 0.0 {
        wheelbase
    } else {
        width.max(1e-3)
    };
    let width = if width.is_finite() && width > 0.0 {
        width.min(0.8 * l)
    } else {
        0.55 * l
    };
    let xr = chart.x_range();
    let yr = chart.y_range();
    let view = ((xr.start, xr.end), (yr.start, yr.end));
    let (body, wheels) = car_outline(pose, l, width, steer);
    if let Some(f) = fill {
        if body.iter().all(|p| inside(*p, view)) {
            chart.draw_series(std::iter::once(Polygon::new(body.clone(), f.filled())))?;
        }
    }
    common::lines(
        chart,
        common::clip_polyline(&body, view.0, view.1),
        edge.stroke_width(s.u(2)),
    )?;
    for w in wheels {
        common::lines(
            chart,
            common::clip_polyline(&w, view.0, view.1),
            palette::INK.stroke_width(s.u(4)),
        )?;
    }
    if pose[2].is_finite() {
        let c = (pose[0], pose[1]);
        let tip = (c.0 + l * pose[2].cos(), c.1 + l * pose[2].sin());
        common::lines(
            chart,
            common::clip_polyline(&[c, tip], view.0, view.1),
            edge.stroke_width(s.u(2)),
        )?;
    }
    Ok(())
}
