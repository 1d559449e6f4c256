//! `solve_times`: the wall-clock time (log scale) and the iterations of every MPC and
//! estimator (MHE, EKF) solve, with the steps where a solve did not converge or the loop used a fallback marked.

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::{SolveRecord, StepRecord};

use crate::report::common::{self, palette, DrawError, Glyph, LegendEntry, Scale};
use crate::report::figure::Figure;
use crate::report::{ReportContext, ReportError};

/// File stem of this figure.
pub const NAME: &str = "solve_times";
/// Pixel size `(width, height)` of the PNG (and the SVG's canvas).
pub const SIZE: (u32, u32) = (1000, 760);

/// The SolveTimes figure.
pub struct SolveTimes;

fn converged(r: &SolveRecord) -> bool {
    r.status.is_converged()
}

/// Seconds-to-display factor and unit for times whose largest value is `max_s`.
fn time_unit(max_s: f64) -> (f64, &'static str) {
    if max_s.is_finite() && max_s < 1e-3 {
        (1e6, "µs")
    } else {
        (1e3, "ms")
    }
}

impl Figure for SolveTimes {
    const NAME: &'static str = NAME;
    const HEADING: &'static str = "Solver effort";

    fn caption(ctx: &ReportContext) -> String {
        format!(
            "Wall-clock time (log scale) and iterations of each MPC and {} solve; red \
             marks show solves that did not converge or where the loop used a fallback.",
            ctx.estimator_label()
        )
    }

    fn size(_ctx: &ReportContext, _steps: &[StepRecord]) -> Result<(u32, u32), ReportError> {
        Ok(SIZE)
    }

    fn draw<DB: DrawingBackend>(
        ctx: &ReportContext,
        steps: &[StepRecord],
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError> {
        let dt = ctx.dt;
        let solves = |est: bool| -> Vec<(f64, &SolveRecord)> {
            steps
                .iter()
                .filter_map(|s| {
                    if est {
                        s.estimator.as_ref().map(|r| (s.t, r))
                    } else {
                        Some((s.t, &s.mpc))
                    }
                })
                .collect()
        };
        let mpc = solves(false);
        let mhe = solves(true);
        let all = || mpc.iter().chain(&mhe);
        let max_s = all()
            .map(|(_, r)| r.time_s)
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let (factor, unit) = time_unit(max_s);
        let positive: Vec<f64> = all()
            .map(|(_, r)| r.time_s * factor)
            .filter(|v| v.is_finite() && *v > 0.0)
            .collect();
        let lo = positive.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = positive.iter().copied().fold(0.0, f64::max);
        let (lo, hi) = if lo.is_finite() {
            let lo = 10f64.powf(lo.log10().floor());
            let hi = 10f64.powf(hi.log10().ceil());
            (lo, if hi <= lo { lo * 10.0 } else { hi })
        } else {
            (1.0, 10.0)
        };
        let not_converged = all().any(|(_, r)| !converged(r));
        let fallback = all().any(|(_, r)| r.fallback);

        let area = common::title(
            root,
            &format!("Solver effort per step ({})", ctx.scenario_name),
            s,
        )?;
        let mut entries = vec![
            LegendEntry::new(
                Glyph::Line {
                    color: palette::TRUTH,
                    width: 2,
                    dashed: false,
                },
                "MPC",
            ),
            LegendEntry::new(
                Glyph::Line {
                    color: palette::ESTIMATE,
                    width: 2,
                    dashed: false,
                },
                ctx.estimator_label(),
            ),
        ];
        if not_converged {
            entries.push(LegendEntry::new(
                Glyph::Ring {
                    color: palette::ALERT,
                    radius: 6,
                },
                "not converged",
            ));
        }
        if fallback {
            entries.push(LegendEntry::new(
                Glyph::Cross {
                    color: palette::ALERT,
                },
                "fallback used",
            ));
        }
        let area = common::legend(&area, &entries, s)?;
        let panels = area.split_evenly((2, 1));
        let t: Vec<f64> = steps.iter().map(|s| s.t).collect();
        let xr = common::time_range(&t, dt);
        let dot_r = common::dot_radius(steps.len());

        // Solve time, log scale.
        // Label the 1, 2, 5 multiples of each decade; the other key points get a grid line only.
        let fmt_log = |v: &f64| {
            let mantissa = v / 10f64.powf(v.log10().floor());
            if [1.0, 2.0, 5.0, 10.0]
                .iter()
                .any(|m| (mantissa - m).abs() < 1e-6 * m)
            {
                common::fmt_sig(*v, 3)
            } else {
                String::new()
            }
        };
        let mut chart = common::panel_builder(&panels[0], false, s)
            .build_cartesian_2d(xr.0..xr.1, (lo..hi).log_scale())?;
        common::style_mesh(
            &mut chart,
            None,
            &format!("solve time ({unit}, log scale)"),
            s,
            &fmt_log,
            10,
        )?;
        for (series, color) in [(&mpc, palette::TRUTH), (&mhe, palette::ESTIMATE)] {
            let pts: Vec<(f64, f64)> = series
                .iter()
                .map(|(t, r)| (*t, r.time_s * factor))
                .map(|(t, v)| (t, if v > 0.0 { v.clamp(lo, hi) } else { f64::NAN }))
                .collect();
            for run in common::finite_runs(pts.clone(), None) {
                chart.draw_series(LineSeries::new(run, color.stroke_width(s.u(1))))?;
            }
            chart.draw_series(
                pts.iter()
                    .filter(|p| p.1.is_finite())
                    .map(|p| Circle::new(*p, s.u(dot_r), color.filled())),
            )?;
            let flagged = |f: &dyn Fn(&SolveRecord) -> bool| -> Vec<(f64, f64)> {
                series
                    .iter()
                    .zip(&pts)
                    .filter(|((_, r), p)| f(r) && p.1.is_finite())
                    .map(|(_, p)| *p)
                    .collect()
            };
            chart.draw_series(
                flagged(&|r| !converged(r))
                    .into_iter()
                    .map(|p| Circle::new(p, s.u(6), palette::ALERT.stroke_width(s.u(2)))),
            )?;
            chart.draw_series(
                flagged(&|r| r.fallback)
                    .into_iter()
                    .map(|p| Cross::new(p, s.u(6), palette::ALERT.stroke_width(s.u(2)))),
            )?;
        }

        // Iterations.
        let it_max = all().map(|(_, r)| r.iterations).max().unwrap_or(1).max(1) as f64;
        let mut chart = common::time_panel(
            &panels[1],
            xr,
            (0.0, it_max * 1.08 + 0.5),
            Some("time t (s)"),
            "iterations",
            s,
        )?;
        for (series, color) in [(&mpc, palette::TRUTH), (&mhe, palette::ESTIMATE)] {
            let pts: Vec<(f64, f64)> = series
                .iter()
                .map(|(t, r)| (*t, r.iterations as f64))
                .collect();
            common::lines(
                &mut chart,
                common::finite_runs(pts.clone(), None),
                color.stroke_width(s.u(1)),
            )?;
            common::dots(&mut chart, pts, dot_r, color, s)?;
        }
        Ok(())
    }
}
