//! `sensor`: one panel per measurement channel over time, ground truth vs the noisy
//! measurement (the seed's Fig. 1a: range and bearing).

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use crate::report::common::{self, palette, DrawError, Glyph, LegendEntry, Scale};
use crate::report::figure::Figure;
use crate::report::{units, ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "sensor";
/// Pixel size `(width, height)` of the seed's figure (two channels); each further channel
/// adds [`PANEL_H`] px.
pub const SIZE: (u32, u32) = (1000, 720);
/// Height of one more panel, px.
pub const PANEL_H: u32 = 220;

/// The sensor figure.
pub struct Sensor;

impl Figure for Sensor {
    const NAME: &'static str = NAME;
    const HEADING: &'static str = "Sensors: truth vs measurement";

    fn caption(ctx: &ReportContext) -> String {
        format!(
            "{}: each measurement channel over time, ground truth and the noisy measurement \
             the {} received.",
            ctx.sensor_title,
            ctx.estimator_label()
        )
    }

    fn size(ctx: &ReportContext, _steps: &[StepRecord]) -> Result<(u32, u32), ReportError> {
        let n = ctx.names.outputs.len() as u32;
        Ok((SIZE.0, SIZE.1 + n.saturating_sub(2) * PANEL_H))
    }

    fn draw<DB: DrawingBackend>(
        ctx: &ReportContext,
        steps: &[StepRecord],
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError> {
        let area = common::title(
            root,
            &format!("{} ({})", ctx.sensor_title, ctx.scenario_name),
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
        let n = ctx.names.outputs.len().max(1);
        let panels = area.split_evenly((n, 1));
        let t: Vec<f64> = steps.iter().map(|s| s.t).collect();
        let xr = common::time_range(&t, ctx.dt);
        let r = common::dot_radius(steps.len());
        let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        for (i, panel) in panels.iter().enumerate() {
            let name = ctx.names.outputs.get(i).map_or("output", String::as_str);
            let clean: Vec<(f64, f64)> = steps
                .iter()
                .map(|s| (s.t, at(&s.measurement_clean, i)))
                .collect();
            let noisy: Vec<(f64, f64)> =
                steps.iter().map(|s| (s.t, at(&s.measurement, i))).collect();
            let yr = common::padded_range(clean.iter().chain(&noisy).map(|p| p.1), 0.06);
            let x_desc = (i + 1 == n).then_some("time t (s)");
            let label = units::label(name);
            let mut chart = common::time_panel(panel, xr, yr, x_desc, &label, s)?;
            // Angles wrap at +-pi: break the truth line there instead of drawing a jump.
            let jump = ctx.angle_output(i).then_some(std::f64::consts::PI);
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
