//! `sensor`: range and bearing over time, ground truth vs the noisy measurement (the seed's
//! Fig. 1a).

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use super::common::{self, palette, DrawError, Figure, Glyph, LegendEntry, Scale};
use super::{validate, ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "sensor";
/// Pixel size `(width, height)` of the PNG (and the SVG's canvas).
pub const SIZE: (u32, u32) = (1000, 720);

struct Sensor<'a> {
    ctx: &'a ReportContext,
    steps: &'a [StepRecord],
}

impl Figure for Sensor<'_> {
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
        let n = steps.len();
        let area = common::title(
            root,
            &format!(
                "Range-bearing sensor at the origin ({})",
                self.ctx.scenario_name
            ),
            s,
        )?;
        let entries = [
            LegendEntry::new(
                Glyph::Line {
                    color: palette::TRUTH,
                    width: 2,
                    dashed: false,
                },
                "ground truth",
            ),
            LegendEntry::new(
                Glyph::Dot {
                    color: palette::MEASURED,
                    radius: 4,
                },
                "noisy measurement",
            ),
        ];
        let area = common::legend(&area, &entries, s)?;
        let panels = area.split_evenly((2, 1));
        let t: Vec<f64> = steps.iter().map(|s| s.t).collect();
        let xr = common::time_range(&t, self.ctx.dt);
        let labels = ["range r (m)", "bearing b (rad)"];
        let r = common::dot_radius(n);
        for (i, panel) in panels.iter().enumerate() {
            let clean: Vec<(f64, f64)> = steps
                .iter()
                .map(|s| (s.t, s.measurement_clean[i]))
                .collect();
            let noisy: Vec<(f64, f64)> = steps.iter().map(|s| (s.t, s.measurement[i])).collect();
            let yr = common::padded_range(clean.iter().chain(&noisy).map(|p| p.1), 0.06);
            let x_desc = (i == 1).then_some("time t (s)");
            let mut chart = common::time_panel(panel, xr, yr, x_desc, labels[i], s)?;
            // Bearing wraps at +-pi: break the truth line there instead of drawing a jump.
            let jump = (i == 1).then_some(std::f64::consts::PI);
            common::dots(&mut chart, noisy, r, palette::MEASURED, s)?;
            common::lines(
                &mut chart,
                common::finite_runs(clean, jump),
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
    common::render_png(&Sensor { ctx, steps })
}

/// Renders the figure as SVG text.
pub fn render_svg(ctx: &ReportContext, steps: &[StepRecord]) -> Result<String, ReportError> {
    validate(ctx, steps)?;
    common::render_svg(&Sensor { ctx, steps })
}
