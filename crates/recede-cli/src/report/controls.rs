//! `controls`: the commanded and the applied (commanded plus actuator noise) `v` and
//! `omega` over time, as the zero-order-hold stairs the robot received, with their bounds.

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use super::common::{self, palette, DrawError, Figure, Glyph, LegendEntry, Scale};
use super::{validate, ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "controls";
/// Pixel size `(width, height)` of the PNG (and the SVG's canvas).
pub const SIZE: (u32, u32) = (1000, 720);

struct Controls<'a> {
    ctx: &'a ReportContext,
    steps: &'a [StepRecord],
}

impl Figure for Controls<'_> {
    fn name(&self) -> &'static str {
        NAME
    }

    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError> {
        let steps = self.steps;
        let dt = self.ctx.dt;
        let area = common::title(root, &format!("Controls ({})", self.ctx.scenario_name), s)?;
        let entries = [
            LegendEntry::new(
                Glyph::Line {
                    color: palette::TRUTH,
                    width: 2,
                    dashed: false,
                },
                "commanded (MPC)",
            ),
            LegendEntry::new(
                Glyph::Line {
                    color: palette::ESTIMATE,
                    width: 2,
                    dashed: false,
                },
                "applied (with actuator noise)",
            ),
            LegendEntry::new(
                Glyph::Line {
                    color: palette::ALERT,
                    width: 2,
                    dashed: true,
                },
                "bounds",
            ),
        ];
        let area = common::legend(&area, &entries, s)?;
        let panels = area.split_evenly((2, 1));
        let t: Vec<f64> = steps.iter().map(|s| s.t).collect();
        let xr = common::time_range(&t, dt);
        let labels = ["v (m/s)", "omega (rad/s)"];
        for (i, panel) in panels.iter().enumerate() {
            let cmd: Vec<f64> = steps.iter().map(|s| s.control_commanded[i]).collect();
            let app: Vec<f64> = steps.iter().map(|s| s.control_applied[i]).collect();
            let bounds: Vec<f64> = [self.ctx.control_lower[i], self.ctx.control_upper[i]]
                .into_iter()
                .filter(|b| b.is_finite())
                .collect();
            let yr = common::padded_range(cmd.iter().chain(&app).chain(&bounds).copied(), 0.08);
            let x_desc = (i == 1).then_some("time t (s)");
            let mut chart = common::time_panel(panel, xr, yr, x_desc, labels[i], s)?;
            for b in &bounds {
                common::dashed_lines(
                    &mut chart,
                    vec![vec![(xr.0, *b), (xr.1, *b)]],
                    palette::ALERT.stroke_width(s.u(2)),
                    s,
                )?;
            }
            common::lines(
                &mut chart,
                common::finite_runs(common::stairs(&t, &app, dt), None),
                palette::ESTIMATE.stroke_width(s.u(2)),
            )?;
            common::lines(
                &mut chart,
                common::finite_runs(common::stairs(&t, &cmd, dt), None),
                palette::TRUTH.stroke_width(s.u(2)),
            )?;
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
    validate(ctx, steps)?;
    common::render_png(&Controls { ctx, steps })
}

/// Renders the figure as SVG text.
pub fn render_svg(ctx: &ReportContext, steps: &[StepRecord]) -> Result<String, ReportError> {
    validate(ctx, steps)?;
    common::render_svg(&Controls { ctx, steps })
}
