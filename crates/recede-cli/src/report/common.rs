//! What the figures share: the bundled font, colours, text sizes, the title, and small
//! data helpers (runs, ranges, tick labels). Drawing helpers live in [`super::canvas`],
//! [`super::legend`] and [`super::axes`]; they are re-exported here, so that every figure
//! reaches them as `common::NAME`.

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use super::ReportError;

pub(crate) use super::axes::*;
pub(crate) use super::canvas::*;
pub(crate) use super::legend::*;

/// DejaVu Sans, bundled so that text needs no system font (see `assets/DejaVuSans-LICENSE.txt`).
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// The family every text of the report uses: the bundled font in bitmaps, the viewer's
/// sans-serif in SVG.
pub(crate) const FONT: &str = "sans-serif";

/// Registers the bundled font with plotters once per process.
pub(crate) fn ensure_font() -> Result<(), ReportError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(ReportError::Font)
    }
}

/// Colours of the report (matplotlib's `tab10`, so the figures read like the usual ones).
pub mod palette {
    use plotters::style::RGBColor;

    /// Ground truth.
    pub const TRUTH: RGBColor = RGBColor(31, 119, 180);
    /// MHE estimate.
    pub const ESTIMATE: RGBColor = RGBColor(255, 127, 14);
    /// The noisy measurement, and what is computed from it alone.
    pub const MEASURED: RGBColor = RGBColor(44, 160, 44);
    /// Bounds, the goal, fallbacks.
    pub const ALERT: RGBColor = RGBColor(214, 39, 40);
    /// The MPC's predicted horizon.
    pub const PREDICTED: RGBColor = RGBColor(148, 103, 189);
    /// Reference path, the MHE-start marker.
    pub const NEUTRAL: RGBColor = RGBColor(110, 110, 110);
    /// Obstacle fill.
    pub const OBSTACLE: RGBColor = RGBColor(190, 190, 190);
    /// Obstacle edge.
    pub const OBSTACLE_EDGE: RGBColor = RGBColor(90, 90, 90);
    /// The robot's body in the animation.
    pub const ROBOT: RGBColor = RGBColor(165, 200, 228);
    /// Text and axes.
    pub const INK: RGBColor = RGBColor(0, 0, 0);
    /// Major grid lines.
    pub const GRID: RGBColor = RGBColor(215, 215, 215);
    /// Minor grid lines.
    pub const GRID_LIGHT: RGBColor = RGBColor(238, 238, 238);
    /// Background.
    pub const PAPER: RGBColor = RGBColor(255, 255, 255);

    /// Every colour above, for the animation's fixed GIF palette.
    pub const ALL: [RGBColor; 14] = [
        TRUTH,
        ESTIMATE,
        MEASURED,
        ALERT,
        PREDICTED,
        NEUTRAL,
        OBSTACLE,
        OBSTACLE_EDGE,
        ROBOT,
        INK,
        GRID,
        GRID_LIGHT,
        PAPER,
        RGBColor(127, 127, 127),
    ];
}

/// Text sizes in plotters units (about 1.2 x the em size in pixels).
pub(crate) const TITLE_SIZE: f64 = 28.0;

pub(crate) const DESC_SIZE: f64 = 21.0;

pub(crate) const LABEL_SIZE: f64 = 17.0;

pub(crate) const LEGEND_SIZE: f64 = 19.0;

/// Width of the y-axis label area of every chart, px.
pub(crate) const Y_LABEL_AREA: u32 = 74;

/// Height of the title strip and of one legend row, px.
pub(crate) const TITLE_H: u32 = 46;

pub(crate) const LEGEND_ROW_H: u32 = 30;

/// A drawing failure from plotters, as text.
#[derive(Debug)]
pub(crate) struct DrawError(pub(crate) String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

/// Pixel scale of a rendering: bitmaps are drawn at [`SUPERSAMPLE`] times their size and
/// averaged down (anti-aliasing every line, marker and glyph); SVG is drawn at 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Scale(pub(crate) u32);

impl Scale {
    /// A length in logical pixels, scaled.
    pub(crate) fn u(self, v: u32) -> u32 {
        v * self.0
    }
    /// A signed length in logical pixels, scaled.
    pub(crate) fn i(self, v: i32) -> i32 {
        v * self.0 as i32
    }
    /// A text size, scaled.
    pub(crate) fn f(self, v: f64) -> f64 {
        v * f64::from(self.0)
    }
}

/// The supersampling factor of bitmaps.
pub(crate) const SUPERSAMPLE: u32 = 2;

/// Font helper: the report's family at `size`, in `color`.
pub(crate) fn text_style(size: f64, color: RGBColor) -> TextStyle<'static> {
    let mut style = TextStyle::from((FONT, size).into_font());
    style.color = color.to_backend_color();
    style
}

pub(crate) fn centered(
    style: TextStyle<'static>,
    h: plotters::style::text_anchor::HPos,
) -> TextStyle<'static> {
    style.pos(plotters::style::text_anchor::Pos::new(
        h,
        plotters::style::text_anchor::VPos::Center,
    ))
}

/// Draws `text` as a title centred in `area`.
pub(crate) fn title_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    size: f64,
    s: Scale,
) -> Result<(), DrawError> {
    let (w, h) = area.dim_in_pixel();
    let style = centered(
        text_style(s.f(size), palette::INK),
        plotters::style::text_anchor::HPos::Center,
    );
    area.draw_text(text, &style, (w as i32 / 2, h as i32 / 2 + s.i(2)))?;
    Ok(())
}

/// Draws the figure title centred in a strip at the top and returns the area below it.
pub(crate) fn title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
    s: Scale,
) -> Result<DrawingArea<DB, Shift>, DrawError> {
    let (top, rest) = root.split_vertically(s.u(TITLE_H));
    title_text(&top, text, TITLE_SIZE, s)?;
    Ok(rest)
}

/// Splits a polyline into runs of finite points; also breaks it where consecutive
/// y values jump by more than `max_jump` (angle wrap-arounds), when given.
pub(crate) fn finite_runs(
    points: impl IntoIterator<Item = (f64, f64)>,
    max_jump: Option<f64>,
) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![];
    let mut run: Vec<(f64, f64)> = vec![];
    for p in points {
        if !(p.0.is_finite() && p.1.is_finite()) {
            if !run.is_empty() {
                runs.push(std::mem::take(&mut run));
            }
            continue;
        }
        if let (Some(j), Some(last)) = (max_jump, run.last()) {
            if (p.1 - last.1).abs() > j {
                runs.push(std::mem::take(&mut run));
            }
        }
        run.push(p);
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// The largest magnitude an axis reaches: values beyond it (a position of 1e308 m) are off
/// the chart, at its edge. It keeps every span finite and far from the float limits, where
/// plotters' tick computation would never end.
pub(crate) const AXIS_LIMIT: f64 = 1e15;

/// An axis range every chart can use: finite, ordered, within `±AXIS_LIMIT`, and wider
/// than a millionth of its magnitude (so that the tick steps are not lost in rounding).
pub(crate) fn sane_range((lo, hi): (f64, f64)) -> (f64, f64) {
    let (lo, hi) = match (lo.is_finite(), hi.is_finite()) {
        (true, true) => (lo.min(hi), lo.max(hi)),
        (true, false) => (lo, lo),
        (false, true) => (hi, hi),
        (false, false) => return (0.0, 1.0),
    };
    let lo = lo.clamp(-AXIS_LIMIT, AXIS_LIMIT);
    let hi = hi.clamp(-AXIS_LIMIT, AXIS_LIMIT);
    let magnitude = lo.abs().max(hi.abs());
    if hi - lo > 1e-6 * magnitude && hi - lo > 1e-12 {
        return (lo, hi);
    }
    let mid = 0.5 * (lo + hi);
    let half = 0.05 * magnitude.max(1.0);
    (mid - half, mid + half)
}

/// The range `[lo, hi]` of the finite values, padded by `pad` of its width on both sides;
/// a single value gets a unit-wide window, no value `[0, 1]`; always a [`sane_range`].
pub(crate) fn padded_range(values: impl IntoIterator<Item = f64>, pad: f64) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values {
        if v.is_finite() {
            // Clamped first, so that the width below is finite.
            lo = lo.min(v.clamp(-AXIS_LIMIT, AXIS_LIMIT));
            hi = hi.max(v.clamp(-AXIS_LIMIT, AXIS_LIMIT));
        }
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let w = hi - lo;
    if w <= 1e-12 * (1.0 + lo.abs()) {
        let half = 0.5 * lo.abs().max(1.0) * 0.1 + 0.05;
        return sane_range((lo - half, hi + half));
    }
    sane_range((lo - pad * w, hi + pad * w))
}

/// Formats a tick value with at most `sig` significant digits, no trailing zeros.
pub(crate) fn fmt_sig(v: f64, sig: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    if mag >= 7 {
        // Far beyond any plotted quantity of a sane run: keep the label short.
        let digits = sig.saturating_sub(1).min(2);
        return format!("{v:.digits$e}");
    }
    let decimals = (sig as i32 - 1 - mag).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The time axis: from the first record to one step past the last.
pub(crate) fn time_range(t: &[f64], dt: f64) -> (f64, f64) {
    let lo = t
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    let hi = t
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let hi = hi + dt;
    if hi - lo <= 0.0 {
        sane_range((lo, lo + 1.0))
    } else {
        sane_range((lo, hi))
    }
}

/// Marker radius for `n` points: smaller when they are dense.
pub(crate) fn dot_radius(n: usize) -> u32 {
    if n <= 150 {
        3
    } else {
        2
    }
}

/// Stairs for a zero-order-hold signal: `(t_k, u_k)` held until `t_k + dt`.
pub(crate) fn stairs(t: &[f64], u: &[f64], dt: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(2 * t.len());
    for (k, (&tk, &uk)) in t.iter().zip(u).enumerate() {
        let next = t.get(k + 1).copied().unwrap_or(tk + dt);
        out.push((tk, uk));
        out.push((next, uk));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_split_on_nan_and_jumps() {
        let pts = vec![
            (0.0, 0.0),
            (1.0, 3.0),
            (2.0, f64::NAN),
            (3.0, 1.0),
            (4.0, -3.0),
        ];
        let runs = finite_runs(pts.clone(), None);
        assert_eq!(runs.len(), 2);
        let runs = finite_runs(pts, Some(std::f64::consts::PI));
        assert_eq!(runs.len(), 3);
    }

    #[test]
    fn ranges_stay_finite_and_wide_near_the_float_limits() {
        for (lo, hi) in [
            (-f64::MAX, f64::MAX),
            (1e308, 1e308),
            (f64::MAX, f64::MAX),
            (-1e308, -1e308 + 1.0),
            (f64::NAN, 1e308),
            (f64::NEG_INFINITY, f64::INFINITY),
            (3.0, 3.0),
            (1e15 - 1.0, 1e15),
        ] {
            let (a, b) = sane_range((lo, hi));
            assert!(
                a.is_finite() && b.is_finite() && a < b,
                "{lo} {hi}: {a} {b}"
            );
            assert!(a >= -AXIS_LIMIT * 1.1 && b <= AXIS_LIMIT * 1.1, "{a} {b}");
            assert!(b - a > 1e-6 * a.abs().max(b.abs()), "{a} {b}");
        }
        let (a, b) = padded_range([-1e308, 1e308, f64::MAX], 0.1);
        assert!(a.is_finite() && b.is_finite() && a < b);
        assert_eq!(sane_range((0.0, 10.0)), (0.0, 10.0));
    }

    #[test]
    fn ranges_are_never_empty() {
        assert_eq!(padded_range([], 0.1), (0.0, 1.0));
        let (lo, hi) = padded_range([2.0, 2.0, f64::NAN], 0.1);
        assert!(lo < 2.0 && hi > 2.0);
        assert_eq!(padded_range([0.0, 10.0], 0.1), (-1.0, 11.0));
    }

    #[test]
    fn clipping() {
        let c = clip_segment((-1.0, 0.5), (2.0, 0.5), (0.0, 1.0), (0.0, 1.0)).unwrap();
        assert_eq!(c, ((0.0, 0.5), (1.0, 0.5)));
        assert!(clip_segment((-1.0, 2.0), (2.0, 2.0), (0.0, 1.0), (0.0, 1.0)).is_none());
        let pieces = clip_polyline(
            &[(0.5, 0.5), (2.0, 0.5), (2.0, 0.6), (0.5, 0.6)],
            (0.0, 1.0),
            (0.0, 1.0),
        );
        assert_eq!(pieces.len(), 2);
    }

    #[test]
    fn significant_digits() {
        assert_eq!(fmt_sig(0.5, 4), "0.5");
        assert_eq!(fmt_sig(12.0, 4), "12");
        assert_eq!(fmt_sig(0.001, 3), "0.001");
        assert_eq!(fmt_sig(-0.1234567, 3), "-0.123");
        assert_eq!(fmt_sig(0.0, 3), "0");
    }
}
