//! The distributions figure: histograms of the per-run results, one series per result.

use super::*;

/// Pixel size `(width, height)` of the distributions figure.
pub const FIGURE_SIZE: (u32, u32) = (1200, 790);

/// The family the figure's text uses: the report's bundled font.
use crate::report::common::{ensure_font, FONT};
const BINS: usize = 24;
const SUPERSAMPLE: u32 = 2;

/// A panel: its label and the per-run value it shows.
type Metric = (String, Box<dyn Fn(&RunOutcome) -> f64>);

/// The panels for a model with `states`: the final distances, one RMSE per state, steps,
/// and with a bound one RMSE / bound per state (the distance to the estimation limit).
fn metrics(states: &[String], bound: bool) -> Vec<Metric> {
    let mut m: Vec<Metric> = vec![
        (
            "final truth-goal distance".into(),
            Box::new(|o: &RunOutcome| o.summary.final_truth_distance),
        ),
        (
            "final estimation error".into(),
            Box::new(|o: &RunOutcome| o.final_estimation_error),
        ),
    ];
    for (i, name) in states.iter().enumerate() {
        m.push((
            format!("RMSE {name}"),
            Box::new(move |o: &RunOutcome| o.summary.rmse.get(i).copied().unwrap_or(f64::NAN)),
        ));
    }
    m.push((
        "steps".into(),
        Box::new(|o: &RunOutcome| o.summary.steps as f64),
    ));
    if bound {
        for (i, name) in states.iter().enumerate() {
            m.push((
                format!("RMSE / bound {name}"),
                Box::new(move |o: &RunOutcome| {
                    let bound = o.bound_rmse.as_ref().and_then(|b| b.get(i).copied());
                    o.summary.rmse.get(i).copied().unwrap_or(f64::NAN) / bound.unwrap_or(f64::NAN)
                }),
            ));
        }
    }
    m
}

/// The `q` quantile of sorted `v` (nearest rank, as [`Percentiles::of`]).
fn quantile(v: &[f64], q: f64) -> f64 {
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// One panel's histograms: the bin range, the counts per series, and how many values of
/// each series lie above the range (drawn in the last bin).
struct Histogram {
    lo: f64,
    hi: f64,
    counts: Vec<Vec<usize>>,
    above: Vec<usize>,
}

fn histogram(values: &[Vec<f64>]) -> Histogram {
    let mut all: Vec<f64> = values.iter().flatten().copied().collect();
    all.sort_by(f64::total_cmp);
    let (lo, hi) = if all.is_empty() {
        (0.0, 1.0)
    } else {
        let lo = all[0].min(0.0);
        // Far outliers (beyond 1.5 times the 99th percentile's span) would squash the
        // rest: the range then ends at the 99th percentile, and what lies above is counted
        // in the last bin and noted in the title.
        let max = all[all.len() - 1];
        let p99 = quantile(&all, 0.99);
        let hi = if max - lo > 1.5 * (p99 - lo) {
            p99
        } else {
            max
        }
        .max(lo);
        if hi - lo <= 1e-12 * (1.0 + lo.abs()) {
            (lo, lo + 1.0_f64.max(lo.abs() * 0.1))
        } else {
            (lo, hi + (hi - lo) * 1e-9)
        }
    };
    // Finite and far from the float limits whatever the values (plotters' ticks would
    // never end near them).
    let (lo, hi) = crate::report::common::sane_range((lo, hi));
    let width = (hi - lo) / BINS as f64;
    let mut counts = vec![vec![0usize; BINS]; values.len()];
    let mut above = vec![0usize; values.len()];
    for (series, vals) in values.iter().enumerate() {
        for &v in vals {
            let bin = ((v - lo) / width).floor();
            let bin = if bin >= BINS as f64 {
                above[series] += 1;
                BINS - 1
            } else {
                bin.max(0.0) as usize
            };
            counts[series][bin] += 1;
        }
    }
    Histogram {
        lo,
        hi,
        counts,
        above,
    }
}

fn series_color(i: usize) -> RGBColor {
    [palette::TRUTH, palette::ESTIMATE, palette::MEASURED][i % 3]
}

fn text(size: f64, s: u32) -> TextStyle<'static> {
    let mut style = TextStyle::from((FONT, size * f64::from(s)).into_font());
    style.color = palette::INK.to_backend_color();
    style
}

fn draw_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> ReportError {
    ReportError::Draw {
        figure: FIGURE_NAME.to_string(),
        message: e.to_string(),
    }
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    results: &[&MonteCarloResult],
    s: u32,
) -> Result<(), ReportError> {
    root.fill(&palette::PAPER).map_err(draw_error)?;
    let first = &results[0].summary;
    let names: Vec<String> = results
        .iter()
        .map(|r| {
            format!(
                "{} ({:.0} % reached the goal)",
                estimator_label(&r.summary.estimator),
                100.0 * r.summary.success_rate
            )
        })
        .collect();
    let title = format!(
        "Monte Carlo: scenario {}, {} seeds from {}",
        first.scenario, first.runs, first.first_seed
    );
    let (top, rest) = root.split_vertically(46 * s);
    let (legend, rest) = rest.split_vertically(30 * s);
    let (w, h) = top.dim_in_pixel();
    let centre = plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Center,
        plotters::style::text_anchor::VPos::Center,
    );
    top.draw_text(
        &title,
        &text(24.0, s).pos(centre),
        (w as i32 / 2, h as i32 / 2),
    )
    .map_err(draw_error)?;
    // The legend: one coloured patch and label per series, centred.
    let left_mid = plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Left,
        plotters::style::text_anchor::VPos::Center,
    );
    let label_style = text(17.0, s).pos(left_mid);
    let widths: Vec<i32> = names
        .iter()
        .map(|n| {
            legend
                .estimate_text_size(n, &label_style)
                .map_or(n.len() as i32 * 9 * s as i32, |(w, _)| w as i32)
        })
        .collect();
    let (patch, gap, entry_gap) = (26 * s as i32, 8 * s as i32, 34 * s as i32);
    let total: i32 =
        widths.iter().map(|w| patch + gap + w).sum::<i32>() + entry_gap * (names.len() as i32 - 1);
    let (lw, lh) = legend.dim_in_pixel();
    let mut x = (lw as i32 - total) / 2;
    let cy = lh as i32 / 2;
    for (i, (name, width)) in names.iter().zip(&widths).enumerate() {
        let color = series_color(i);
        let rect = [(x, cy - 7 * s as i32), (x + patch, cy + 7 * s as i32)];
        legend
            .draw(&Rectangle::new(rect, color.mix(0.5).filled()))
            .map_err(draw_error)?;
        legend
            .draw(&Rectangle::new(rect, color.stroke_width(s)))
            .map_err(draw_error)?;
        legend
            .draw_text(name, &label_style, (x + patch + gap, cy))
            .map_err(draw_error)?;
        x += patch + gap + width + entry_gap;
    }
    let bound = results.iter().any(|r| super::has_bound(r));
    let metrics = metrics(&first.states, bound);
    let columns = if metrics.len() > 9 { 4 } else { 3 };
    let rows = metrics.len().div_ceil(columns);
    for (panel, (label, metric)) in rest.split_evenly((rows, columns)).iter().zip(&metrics) {
        let values: Vec<Vec<f64>> = results
            .iter()
            .map(|r| {
                r.runs
                    .iter()
                    .map(|run| &run.outcome)
                    .filter(|o| o.finished())
                    .map(metric.as_ref())
                    .filter(|v| v.is_finite())
                    .collect()
            })
            .collect();
        let hist = histogram(&values);
        let top_count = hist
            .counts
            .iter()
            .flatten()
            .copied()
            .max()
            .unwrap_or(0)
            .max(1);
        let above: usize = hist.above.iter().sum();
        let caption = if above > 0 {
            format!("{label} (+{above} off scale, in the last bin)")
        } else {
            label.clone()
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(caption, text(17.0, s))
            .margin(8 * s)
            .margin_right(22 * s)
            .x_label_area_size(34 * s)
            .y_label_area_size(52 * s)
            .build_cartesian_2d(hist.lo..hist.hi, 0.0..(top_count as f64 * 1.08))
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .bold_line_style(palette::GRID.stroke_width(s))
            .light_line_style(palette::GRID_LIGHT.stroke_width(s))
            .axis_style(palette::INK.stroke_width(s))
            .label_style(text(14.0, s))
            .set_all_tick_mark_size(4 * s)
            .max_light_lines(0)
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|v| fmt_tick(*v))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(draw_error)?;
        let width = (hist.hi - hist.lo) / BINS as f64;
        for (series, counts) in hist.counts.iter().enumerate() {
            let color = series_color(series);
            let fill = color
                .mix(if results.len() > 1 { 0.35 } else { 0.6 })
                .filled();
            chart
                .draw_series(
                    counts
                        .iter()
                        .enumerate()
                        .filter(|(_, &c)| c > 0)
                        .map(|(b, &c)| {
                            let x0 = hist.lo + b as f64 * width;
                            Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], fill)
                        }),
                )
                .map_err(draw_error)?;
            chart
                .draw_series(
                    counts
                        .iter()
                        .enumerate()
                        .filter(|(_, &c)| c > 0)
                        .map(|(b, &c)| {
                            let x0 = hist.lo + b as f64 * width;
                            Rectangle::new(
                                [(x0, 0.0), (x0 + width, c as f64)],
                                color.stroke_width(s),
                            )
                        }),
                )
                .map_err(draw_error)?;
        }
    }
    root.present().map_err(draw_error)?;
    Ok(())
}

/// A tick label with at most 3 significant digits.
fn fmt_tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-3..5).contains(&mag) {
        return format!("{v:.1e}");
    }
    let decimals = (2 - mag).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Renders the distributions figure of one result, or of several overlaid (one colour
/// each, as in a comparison), as PNG bytes and SVG text. The figure shows only
/// reproducible numbers, so the same seeds give the same bytes whatever `jobs` was.
pub fn render_figure(results: &[&MonteCarloResult]) -> Result<(Vec<u8>, String), ReportError> {
    if results.is_empty() || results[0].runs.is_empty() {
        return Err(ReportError::NoSteps);
    }
    ensure_font()?;
    let (w, h) = FIGURE_SIZE;
    let k = SUPERSAMPLE;
    let mut big = vec![255u8; (w * k) as usize * (h * k) as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut big, (w * k, h * k)).into_drawing_area();
        draw_figure(&root, results, k)?;
    }
    let rgb = crate::report::common::downsample(&big, w, h, k);
    let png_bytes =
        crate::report::encode::png_rgb(&rgb, w, h).map_err(|message| ReportError::Encode {
            file: format!("{FIGURE_NAME}.png"),
            message,
        })?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw_figure(&root, results, 1)?;
    }
    Ok((png_bytes, svg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histograms_count_every_value_once() {
        let h = histogram(&[vec![0.0, 0.5, 1.0, 100.0], vec![0.25]]);
        let total: usize = h.counts.iter().flatten().sum();
        assert_eq!(total, 5);
        let h = histogram(&[vec![2.0, 2.0]]);
        assert!(h.hi > h.lo);
        assert_eq!(h.counts[0].iter().sum::<usize>(), 2);
        let h = histogram(&[vec![]]);
        assert_eq!((h.lo, h.hi), (0.0, 1.0));
    }

    #[test]
    fn ticks() {
        assert_eq!(fmt_tick(0.0123), "0.0123");
        assert_eq!(fmt_tick(12.0), "12");
        assert_eq!(fmt_tick(0.5), "0.5");
        assert_eq!(fmt_tick(1e-5), "1.0e-5");
    }
}
