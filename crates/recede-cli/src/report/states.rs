//! `states`: `px`, `py` and `theta` over time: ground truth, the estimate the controller
//! used, the position computed from each measurement alone (`px = r cos b`,
//! `py = r sin b`) and the reference, with the step where the MHE starts marked (the seed's
//! Fig. 1b).

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use super::common::{self, palette, DrawError, Figure, Glyph, LegendEntry, Scale};
use super::{estimator_start, validate, ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "states";
/// Pixel size `(width, height)` of the PNG (and the SVG's canvas).
pub const SIZE: (u32, u32) = (1000, 1000);

struct States<'a> {
    ctx: &'a ReportContext,
    steps: &'a [StepRecord],
}

/// The position computed from one measurement alone.
pub fn position_from_measurement(m: [f64; 2]) -> [f64; 2] {
    [m[0] * m[1].cos(), m[0] * m[1].sin()]
}

impl Figure for States<'_> {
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
        let mhe = estimator_start(steps).map(|k| steps[k].t);
        let area = common::title(
            root,
            &format!(
                "State: ground truth vs estimate ({})",
                self.ctx.scenario_name
            ),
            s,
        )?;
        let mut entries = vec![
            LegendEntry::new(
                Glyph::Line {
                    color: palette::TRUTH,
                    width: 2,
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
                Glyph::Dot {
                    color: palette::MEASURED,
                    radius: 4,
                },
                "from measurement (r cos b, r sin b)",
            ),
            LegendEntry::new(
                Glyph::Line {
                    color: palette::NEUTRAL,
                    width: 1,
                    dashed: true,
                },
                "reference",
            ),
        ];
        if let Some(t0) = mhe {
            entries.push(LegendEntry::new(
                Glyph::Line {
                    color: palette::ALERT,
                    width: 1,
                    dashed: true,
                },
                format!("MHE starts (t = {} s)", common::fmt_sig(t0, 4)),
            ));
        }
        let area = common::legend(&area, &entries, s)?;
        let panels = area.split_evenly((3, 1));
        let t: Vec<f64> = steps.iter().map(|s| s.t).collect();
        let xr = common::time_range(&t, dt);
        let labels = ["px (m)", "py (m)", "theta (rad)"];
        let r = common::dot_radius(steps.len());
        for (i, panel) in panels.iter().enumerate() {
            let truth: Vec<(f64, f64)> = steps.iter().map(|s| (s.t, s.truth[i])).collect();
            let est: Vec<(f64, f64)> = steps.iter().map(|s| (s.t, s.estimate[i])).collect();
            let reference: Vec<(f64, f64)> = steps.iter().map(|s| (s.t, s.reference[i])).collect();
            let measured: Vec<(f64, f64)> = if i < 2 {
                steps
                    .iter()
                    .map(|s| {
                        let y = [s.measurement[0], s.measurement[1]];
                        (s.t, position_from_measurement(y)[i])
                    })
                    .collect()
            } else {
                vec![]
            };
            let yr = common::padded_range(
                truth
                    .iter()
                    .chain(&est)
                    .chain(&reference)
                    .chain(&measured)
                    .map(|p| p.1),
                0.06,
            );
            let x_desc = (i == 2).then_some("time t (s)");
            let mut chart = common::time_panel(panel, xr, yr, x_desc, labels[i], s)?;
            let jump = (i == 2).then_some(std::f64::consts::PI);
            common::dashed_lines(
                &mut chart,
                common::finite_runs(reference, jump),
                palette::NEUTRAL.stroke_width(s.u(1)),
                s,
            )?;
            common::dots(&mut chart, measured, r, palette::MEASURED, s)?;
            common::lines(
                &mut chart,
                common::finite_runs(truth, jump),
                palette::TRUTH.stroke_width(s.u(2)),
            )?;
            common::dashed_lines(
                &mut chart,
                common::finite_runs(est, jump),
                palette::ESTIMATE.stroke_width(s.u(2)),
                s,
            )?;
            if let Some(t0) = mhe {
                common::dashed_lines(
                    &mut chart,
                    vec![vec![(t0, yr.0), (t0, yr.1)]],
                    palette::ALERT.stroke_width(s.u(1)),
                    s,
                )?;
            }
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
    common::render_png(&States { ctx, steps })
}

/// Renders the figure as SVG text.
pub fn render_svg(ctx: &ReportContext, steps: &[StepRecord]) -> Result<String, ReportError> {
    validate(ctx, steps)?;
    common::render_svg(&States { ctx, steps })
}
