//! `controls`: one panel per input: the commanded and the applied (commanded plus actuator
//! noise) control over time, as the zero-order-hold stairs the robot received, with their bounds.

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use crate::report::common::{self, palette, DrawError, Glyph, LegendEntry, Scale};
use crate::report::figure::Figure;
use crate::report::{units, ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "controls";
/// Pixel size `(width, height)` of the seed's figure (two inputs); each further input adds
/// [`PANEL_H`] px.
pub const SIZE: (u32, u32) = (1000, 720);
/// Height of one more panel, px.
pub const PANEL_H: u32 = 220;

/// The Controls figure.
pub struct Controls;

impl Figure for Controls {
    const NAME: &'static str = NAME;
    const HEADING: &'static str = "Controls";

    fn caption(_ctx: &ReportContext) -> String {
        "The controls the MPC commanded and the ones the robot received (with actuator \
         noise), held over each sample, one panel per input, with their bounds."
            .to_string()
    }

    fn size(ctx: &ReportContext, _steps: &[StepRecord]) -> Result<(u32, u32), ReportError> {
        let n = ctx.names.controls.len() as u32;
        Ok((SIZE.0, SIZE.1 + n.saturating_sub(2) * PANEL_H))
    }

    fn draw<DB: DrawingBackend>(
        ctx: &ReportContext,
        steps: &[StepRecord],
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError> {
        let dt = ctx.dt;
        let area = common::title(root, &format!("Controls ({})", ctx.scenario_name), s)?;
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
        let n = ctx.names.controls.len().max(1);
        let panels = area.split_evenly((n, 1));
        let t: Vec<f64> = steps.iter().map(|s| s.t).collect();
        let xr = common::time_range(&t, dt);
        let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        for (i, panel) in panels.iter().enumerate() {
            let name = ctx.names.controls.get(i).map_or("control", String::as_str);
            let cmd: Vec<f64> = steps.iter().map(|s| at(&s.control_commanded, i)).collect();
            let app: Vec<f64> = steps.iter().map(|s| at(&s.control_applied, i)).collect();
            let bounds: Vec<f64> = [at(&ctx.control_lower, i), at(&ctx.control_upper, i)]
                .into_iter()
                .filter(|b| b.is_finite())
                .collect();
            let yr = common::padded_range(cmd.iter().chain(&app).chain(&bounds).copied(), 0.08);
            let x_desc = (i + 1 == n).then_some("time t (s)");
            let label = units::label(name);
            let mut chart = common::time_panel(panel, xr, yr, x_desc, &label, s)?;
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
