//! `path`: the plane with equal axis scales: the ground-truth and estimated paths, start,
//! goal (with its heading), the range-bearing sensor at the origin, obstacles with their
//! keep-out circle, the tracking reference, and the robot's footprint at its final pose.
//!
//! The plane's view and its static elements are shared with the [animation](super::animation).

use std::f64::consts::PI;

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use super::common::{self, palette, Chart, DrawError, Figure, Glyph, LegendEntry, Scale};
use super::{validate, ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "path";
/// Width of the PNG in pixels; the height follows the data's aspect ratio (equal scales),
/// between [`MIN_PLOT_HEIGHT`] and [`MAX_PLOT_HEIGHT`] px of plot.
pub const WIDTH: u32 = 900;
/// The least height of the plot area, px.
pub const MIN_PLOT_HEIGHT: u32 = 320;
/// The greatest height of the plot area, px.
pub const MAX_PLOT_HEIGHT: u32 = 860;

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

/// The bounding box of what a plane figure shows (without padding): paths, start, goal,
/// sensor, obstacles, reference; with `predicted`, the MPC's horizons too, but never more
/// than half the other content's size beyond it (a wild plan must not shrink the rest).
pub(crate) fn content_box(
    ctx: &ReportContext,
    steps: &[StepRecord],
    predicted: bool,
) -> ((f64, f64), (f64, f64)) {
    let mut xs: Vec<f64> = vec![0.0, ctx.goal[0]];
    let mut ys: Vec<f64> = vec![0.0, ctx.goal[1]];
    for s in steps {
        xs.extend([s.truth[0], s.estimate[0]]);
        ys.extend([s.truth[1], s.estimate[1]]);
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
            for p in &s.predicted {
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
    e.push(LegendEntry::new(
        Glyph::Triangle {
            color: palette::INK,
        },
        "sensor",
    ));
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

/// Draws the plane's mesh and its static elements: obstacles, reference, sensor, goal.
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
    let sensor = chart.backend_coord(&(0.0, 0.0));
    let base = area.get_base_pixel();
    if inside((0.0, 0.0), view) {
        common::draw_triangle_px(
            &area,
            (sensor.0 - base.0, sensor.1 - base.1),
            9,
            palette::INK,
            s,
        )?;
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
const PAD: f64 = 0.06;

struct PathFigure<'a> {
    ctx: &'a ReportContext,
    steps: &'a [StepRecord],
    entries: Vec<LegendEntry>,
    content: ((f64, f64), (f64, f64)),
    size: (u32, u32),
}

impl<'a> PathFigure<'a> {
    fn new(ctx: &'a ReportContext, steps: &'a [StepRecord]) -> Result<Self, ReportError> {
        validate(ctx, steps)?;
        let mut entries = vec![
            LegendEntry::new(
                Glyph::Line {
                    color: palette::TRUTH,
                    width: 3,
                    dashed: false,
                },
                "ground truth",
            ),
            LegendEntry::new(
                Glyph::Line {
                    color: palette::ESTIMATE,
                    width: 2,
                    dashed: true,
                },
                "estimate",
            ),
            LegendEntry::new(
                Glyph::Ring {
                    color: palette::MEASURED,
                    radius: 8,
                },
                "start",
            ),
        ];
        entries.extend(scene_legend(ctx));
        entries.push(LegendEntry::new(
            Glyph::Ring {
                color: palette::TRUTH,
                radius: 9,
            },
            "robot at the end",
        ));
        let content = content_box(ctx, steps, false);
        // Make room for the robot's footprint around the content.
        let span = (content.0 .1 - content.0 .0).max(content.1 .1 - content.1 .0);
        let r = robot_radius(ctx, span);
        let content = (
            (content.0 .0 - r, content.0 .1 + r),
            (content.1 .0 - r, content.1 .1 + r),
        );
        let legend_h = measure_legend(&entries, WIDTH)?;
        let pw = WIDTH - MARGIN_LEFT - MARGIN_RIGHT - Y_LABEL_AREA;
        let ph = plot_height(content, PAD, pw, (MIN_PLOT_HEIGHT, MAX_PLOT_HEIGHT));
        let h = common::TITLE_H + legend_h + MARGIN_TOP + MARGIN_BOTTOM + X_LABEL_AREA + ph;
        Ok(Self {
            ctx,
            steps,
            entries,
            content,
            size: (WIDTH, h),
        })
    }

    fn areas<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
        let (_, rest) = root.split_vertically(s.u(common::TITLE_H));
        let h = common::legend_height(&self.entries, self.size.0);
        rest.split_vertically(s.u(h))
    }
}

impl Figure for PathFigure<'_> {
    fn name(&self) -> &'static str {
        NAME
    }

    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError> {
        common::title(
            root,
            &format!("Path in the plane ({})", self.ctx.scenario_name),
            s,
        )?;
        let (legend_area, plot) = self.areas(root, s);
        common::legend(&legend_area, &self.entries, s)?;
        let mut chart = plane_chart(&plot, self.content, PAD, s)?;
        draw_scene(&mut chart, self.ctx, s)?;
        let truth: Vec<(f64, f64)> = self
            .steps
            .iter()
            .map(|s| (s.truth[0], s.truth[1]))
            .collect();
        let est: Vec<(f64, f64)> = self
            .steps
            .iter()
            .map(|s| (s.estimate[0], s.estimate[1]))
            .collect();
        common::lines(
            &mut chart,
            common::finite_runs(truth, None),
            palette::TRUTH.stroke_width(s.u(3)),
        )?;
        common::dashed_lines(
            &mut chart,
            common::finite_runs(est, None),
            palette::ESTIMATE.stroke_width(s.u(2)),
            s,
        )?;
        let xr = chart.x_range();
        let span = xr.end - xr.start;
        let r = robot_radius(self.ctx, span);
        if let Some(last) = self.steps.last() {
            let pose = [last.truth[0], last.truth[1], last.truth[2]];
            draw_robot(&mut chart, pose, r, None, palette::TRUTH, s)?;
        }
        let start = &self.steps[0].truth;
        if start[0].is_finite() && start[1].is_finite() {
            chart.draw_series(std::iter::once(Circle::new(
                (start[0], start[1]),
                s.u(11),
                palette::MEASURED.stroke_width(s.u(3)),
            )))?;
        }
        Ok(())
    }
}

/// Renders the figure as PNG bytes.
///
/// # Errors
///
/// [`ReportError::NoSteps`] for an empty run, [`ReportError::InvalidContext`] for a `dt`
/// that is not a positive number, [`ReportError::Draw`] or [`ReportError::Encode`] if drawing
/// or encoding fails.
pub fn render_png(ctx: &ReportContext, steps: &[StepRecord]) -> Result<Vec<u8>, ReportError> {
    common::render_png(&PathFigure::new(ctx, steps)?)
}

/// Renders the figure as SVG text.
pub fn render_svg(ctx: &ReportContext, steps: &[StepRecord]) -> Result<String, ReportError> {
    common::render_svg(&PathFigure::new(ctx, steps)?)
}

/// Where the plot sits in the path figure's image and what it shows, e.g. to find the pixel
/// of a data point (see [`PlotGeometry::to_pixel`]).
pub fn geometry(ctx: &ReportContext, steps: &[StepRecord]) -> Result<PlotGeometry, ReportError> {
    let fig = PathFigure::new(ctx, steps)?;
    let mut s = String::new();
    let root = SVGBackend::with_string(&mut s, fig.size).into_drawing_area();
    let err = |e: DrawError| ReportError::Draw {
        figure: NAME.to_string(),
        message: e.0,
    };
    let (_, plot) = fig.areas(&root, Scale(1));
    let chart = plane_chart(&plot, fig.content, PAD, Scale(1)).map_err(err)?;
    Ok(chart_geometry(&chart, fig.size))
}
