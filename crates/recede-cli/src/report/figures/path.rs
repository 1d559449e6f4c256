//! `path`: the plane with equal axis scales: the ground-truth and estimated paths, start,
//! goal (with its heading), the landmarks, obstacles with their keep-out circle, the
//! tracking reference, and the robot's body (a disc or a car) at its final pose. Only for a
//! model with a planar pose.

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use crate::report::common::{self, palette, DrawError, Glyph, LegendEntry, Scale};
use crate::report::figure::Figure;
use crate::report::plane::{
    self, content_box, draw_scene, measure_legend, plane_chart, plot_height, robot_radius,
    scene_legend, PlotGeometry, MARGIN_BOTTOM, MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, PAD,
    X_LABEL_AREA, Y_LABEL_AREA,
};
use crate::report::{validate, ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "path";
/// Width of the PNG in pixels; the height follows the data's aspect ratio (equal scales),
/// between [`MIN_PLOT_HEIGHT`] and [`MAX_PLOT_HEIGHT`] px of plot.
pub const WIDTH: u32 = 900;
/// The least height of the plot area, px.
pub const MIN_PLOT_HEIGHT: u32 = 320;
/// The greatest height of the plot area, px.
pub const MAX_PLOT_HEIGHT: u32 = 860;

/// The path figure.
pub struct PathFigure;

/// What the figure lays out before drawing.
struct Layout<'a> {
    ctx: &'a ReportContext,
    steps: &'a [StepRecord],
    entries: Vec<LegendEntry>,
    content: ((f64, f64), (f64, f64)),
    size: (u32, u32),
}

impl<'a> Layout<'a> {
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
        let r = plane::body_reach(ctx, span);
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

impl Figure for PathFigure {
    const NAME: &'static str = NAME;
    const HEADING: &'static str = "Path in the plane";

    fn caption(_ctx: &ReportContext) -> String {
        "The path in the plane (equal scales): ground truth and estimate, start, goal \
         with its heading, the landmarks, obstacles with their keep-out circle and the \
         tracking reference where the scenario has them."
            .to_string()
    }

    fn applies(ctx: &ReportContext) -> bool {
        ctx.pose.is_some()
    }

    fn size(ctx: &ReportContext, steps: &[StepRecord]) -> Result<(u32, u32), ReportError> {
        Ok(Layout::new(ctx, steps)?.size)
    }

    fn draw<DB: DrawingBackend>(
        ctx: &ReportContext,
        steps: &[StepRecord],
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError> {
        let lay = Layout::new(ctx, steps).map_err(|e| DrawError(e.to_string()))?;
        let this = &lay;
        common::title(
            root,
            &format!("Path in the plane ({})", this.ctx.scenario_name),
            s,
        )?;
        let (legend_area, plot) = this.areas(root, s);
        common::legend(&legend_area, &this.entries, s)?;
        let mut chart = plane_chart(&plot, this.content, PAD, s)?;
        draw_scene(&mut chart, this.ctx, s)?;
        let truth: Vec<(f64, f64)> = this.steps.iter().map(|s| this.ctx.xy(&s.truth)).collect();
        let est: Vec<(f64, f64)> = this
            .steps
            .iter()
            .map(|s| this.ctx.xy(&s.estimate))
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
        let r = robot_radius(this.ctx, span);
        if let Some(last) = this.steps.last() {
            plane::draw_body(
                &mut chart,
                this.ctx,
                &last.truth,
                r,
                None,
                palette::TRUTH,
                s,
            )?;
        }
        let start = this.ctx.xy(&this.steps[0].truth);
        if start.0.is_finite() && start.1.is_finite() {
            chart.draw_series(std::iter::once(Circle::new(
                start,
                s.u(11),
                palette::MEASURED.stroke_width(s.u(3)),
            )))?;
        }
        Ok(())
    }
}

/// Where the plot sits in the path figure's image and what it shows, e.g. to find the pixel
/// of a data point (see [`PlotGeometry::to_pixel`]).
pub fn geometry(ctx: &ReportContext, steps: &[StepRecord]) -> Result<PlotGeometry, ReportError> {
    let fig = Layout::new(ctx, steps)?;
    let mut s = String::new();
    let root = SVGBackend::with_string(&mut s, fig.size).into_drawing_area();
    let err = |e: DrawError| ReportError::Draw {
        figure: NAME.to_string(),
        message: e.0,
    };
    let (_, plot) = fig.areas(&root, Scale(1));
    let chart = plane_chart(&plot, fig.content, PAD, Scale(1)).map_err(err)?;
    Ok(plane::chart_geometry(&chart, fig.size))
}
