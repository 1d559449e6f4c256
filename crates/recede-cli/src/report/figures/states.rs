//! `states`: one panel per model state over time: ground truth, the estimate the controller
//! used, the value one measurement alone gives where a sensor inverts the state (the
//! position from range-bearing, `px = r cos b`, or a position fix), the reference, and the
//! step where the estimator starts (the seed's Fig. 1b).

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use crate::report::common::{self, palette, DrawError, Glyph, LegendEntry, Scale};
use crate::report::figure::Figure;
use crate::report::{estimator_start, units, FromMeasurement, ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "states";
/// Pixel size `(width, height)` of the seed's figure (three states); each further state
/// adds [`PANEL_H`] px.
pub const SIZE: (u32, u32) = (1000, 1000);
/// Height of one more panel, px.
pub const PANEL_H: u32 = 260;

/// The states figure.
pub struct States;

/// The position computed from one range-bearing measurement of a landmark at the origin.
pub fn position_from_measurement(m: [f64; 2]) -> [f64; 2] {
    [m[0] * m[1].cos(), m[0] * m[1].sin()]
}

/// The label of the "from measurement" dots.
fn measured_label(ctx: &ReportContext) -> &'static str {
    let all = ctx.from_measurement.iter().flatten();
    let rb = all
        .clone()
        .any(|m| matches!(m, FromMeasurement::RangeBearing { .. }));
    let direct = all
        .into_iter()
        .any(|m| matches!(m, FromMeasurement::Output(_)));
    match (rb, direct) {
        (true, false) => "from measurement (r cos b, r sin b)",
        (true, true) => "from measurement (r cos b, r sin b, or measured directly)",
        _ => "from measurement",
    }
}

impl Figure for States {
    const NAME: &'static str = NAME;
    const HEADING: &'static str = "State: truth, estimate, measurement";

    fn caption(ctx: &ReportContext) -> String {
        format!(
            "The state over time, one panel per state: ground truth, the estimate the \
             controller used, and the value one measurement alone gives where a sensor \
             measures the state. The dashed vertical line marks the step where the {} starts.",
            ctx.estimator_label()
        )
    }

    fn size(ctx: &ReportContext, _steps: &[StepRecord]) -> Result<(u32, u32), ReportError> {
        let n = ctx.names.states.len() as u32;
        Ok((SIZE.0, SIZE.1 + n.saturating_sub(3) * PANEL_H))
    }

    fn draw<DB: DrawingBackend>(
        ctx: &ReportContext,
        steps: &[StepRecord],
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError> {
        let dt = ctx.dt;
        let start = estimator_start(steps).map(|k| steps[k].t);
        let area = common::title(
            root,
            &format!("State: ground truth vs estimate ({})", ctx.scenario_name),
            s,
        )?;
        let line = |color, dashed| Glyph::Line {
            color,
            width: 2,
            dashed,
        };
        let mut entries = vec![
            LegendEntry::new(line(palette::TRUTH, false), "ground truth"),
            LegendEntry::new(line(palette::ESTIMATE, true), "estimate"),
        ];
        if ctx.from_measurement.iter().any(Option::is_some) {
            entries.push(LegendEntry::new(
                Glyph::Dot {
                    color: palette::MEASURED,
                    radius: 4,
                },
                measured_label(ctx),
            ));
        }
        entries.push(LegendEntry::new(
            Glyph::Line {
                color: palette::NEUTRAL,
                width: 1,
                dashed: true,
            },
            "reference",
        ));
        if let Some(t0) = start {
            entries.push(LegendEntry::new(
                Glyph::Line {
                    color: palette::ALERT,
                    width: 1,
                    dashed: true,
                },
                format!(
                    "{} starts (t = {} s)",
                    ctx.estimator_label(),
                    common::fmt_sig(t0, 4)
                ),
            ));
        }
        let area = common::legend(&area, &entries, s)?;
        let n = ctx.names.states.len().max(1);
        let panels = area.split_evenly((n, 1));
        let t: Vec<f64> = steps.iter().map(|s| s.t).collect();
        let xr = common::time_range(&t, dt);
        let r = common::dot_radius(steps.len());
        let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        for (i, panel) in panels.iter().enumerate() {
            let name = ctx.names.states.get(i).map_or("state", String::as_str);
            let truth: Vec<(f64, f64)> = steps.iter().map(|s| (s.t, at(&s.truth, i))).collect();
            let est: Vec<(f64, f64)> = steps.iter().map(|s| (s.t, at(&s.estimate, i))).collect();
            let reference: Vec<(f64, f64)> =
                steps.iter().map(|s| (s.t, at(&s.reference, i))).collect();
            let measured: Vec<(f64, f64)> = match ctx.from_measurement.get(i) {
                Some(Some(m)) => steps
                    .iter()
                    .map(|s| (s.t, m.value(&s.measurement)))
                    .collect(),
                _ => vec![],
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
            let x_desc = (i + 1 == n).then_some("time t (s)");
            let label = units::label(name);
            let mut chart = common::time_panel(panel, xr, yr, x_desc, &label, s)?;
            let jump = ctx.angle_state(i).then_some(std::f64::consts::PI);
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
            if let Some(t0) = start {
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
