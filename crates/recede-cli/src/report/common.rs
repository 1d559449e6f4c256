//! What the figures share: the bundled font, colours, text sizes, the legend, a
//! backend-independent render driver (PNG and SVG) and small data helpers.

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use super::encode;
use super::ReportError;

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

/// A figure that draws itself on any plotters backend.
pub(crate) trait Figure {
    /// File stem (`sensor`, `states`, ...).
    fn name(&self) -> &'static str;
    /// Pixel size `(width, height)` of the output image.
    fn size(&self) -> (u32, u32);
    /// Draws the whole figure on `root` (already filled white), whose size is
    /// [`Figure::size`] times `s`.
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError>;
}

/// Averages `k x k` blocks of an RGB image `(w * k) x (h * k)` into one pixel each.
pub(crate) fn downsample(big: &[u8], w: u32, h: u32, k: u32) -> Vec<u8> {
    if k == 1 {
        return big.to_vec();
    }
    downsample_rect(big, w as usize, k, (0, 0, w as usize, h as usize))
}

/// Averages the `k x k` blocks of the rectangle `(x, y, w, h)` (in output pixels) of an RGB
/// image whose output width is `out_w`; returns the rectangle's `w * h` pixels.
pub(crate) fn downsample_rect(
    big: &[u8],
    out_w: usize,
    k: u32,
    (x, y, w, h): (usize, usize, usize, usize),
) -> Vec<u8> {
    let k = k as usize;
    let bw = out_w * k;
    let n = (k * k) as u32;
    let mut out = Vec::with_capacity(w * h * 3);
    for oy in y..y + h {
        for ox in x..x + w {
            let mut acc = [0u32; 3];
            for dy in 0..k {
                let start = ((oy * k + dy) * bw + ox * k) * 3;
                for px in big[start..start + 3 * k].chunks_exact(3) {
                    acc[0] += u32::from(px[0]);
                    acc[1] += u32::from(px[1]);
                    acc[2] += u32::from(px[2]);
                }
            }
            out.extend(acc.iter().map(|&a| ((a + n / 2) / n) as u8));
        }
    }
    out
}

/// Draws on a white RGB canvas of `size` times `s` with `f`.
pub(crate) fn draw_bitmap(
    size: (u32, u32),
    s: Scale,
    name: &str,
    f: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), DrawError>,
) -> Result<Vec<u8>, ReportError> {
    ensure_font()?;
    let (w, h) = (s.u(size.0), s.u(size.1));
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let drawn = root
            .fill(&palette::PAPER)
            .map_err(DrawError::from)
            .and_then(|()| f(&root))
            .and_then(|()| root.present().map_err(DrawError::from));
        drawn.map_err(|e| ReportError::Draw {
            figure: name.to_string(),
            message: e.0,
        })?;
    }
    Ok(buf)
}

/// Renders `fig` to RGB pixels (row-major, 3 bytes a pixel), anti-aliased by supersampling.
pub(crate) fn render_rgb<F: Figure>(fig: &F) -> Result<Vec<u8>, ReportError> {
    let (w, h) = fig.size();
    let s = Scale(SUPERSAMPLE);
    let big = draw_bitmap((w, h), s, fig.name(), |root| fig.draw(root, s))?;
    Ok(downsample(&big, w, h, SUPERSAMPLE))
}

/// Renders `fig` as PNG bytes.
pub(crate) fn render_png<F: Figure>(fig: &F) -> Result<Vec<u8>, ReportError> {
    let (w, h) = fig.size();
    let rgb = render_rgb(fig)?;
    encode::png_rgb(&rgb, w, h).map_err(|message| ReportError::Encode {
        file: format!("{}.png", fig.name()),
        message,
    })
}

/// Renders `fig` as SVG text.
pub(crate) fn render_svg<F: Figure>(fig: &F) -> Result<String, ReportError> {
    ensure_font()?;
    let (w, h) = fig.size();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (w, h)).into_drawing_area();
        let drawn = root
            .fill(&palette::PAPER)
            .map_err(DrawError::from)
            .and_then(|()| fig.draw(&root, Scale(1)))
            .and_then(|()| root.present().map_err(DrawError::from));
        drawn.map_err(|e| ReportError::Draw {
            figure: fig.name().to_string(),
            message: e.0,
        })?;
    }
    Ok(out)
}

/// Font helper: the report's family at `size`, in `color`.
pub(crate) fn text_style(size: f64, color: RGBColor) -> TextStyle<'static> {
    let mut style = TextStyle::from((FONT, size).into_font());
    style.color = color.to_backend_color();
    style
}

fn centered(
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

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Glyph {
    /// A line of this colour and width; dashed when `dashed`.
    Line {
        color: RGBColor,
        width: u32,
        dashed: bool,
    },
    /// A round marker.
    Dot { color: RGBColor, radius: u32 },
    /// An open circle.
    Ring { color: RGBColor, radius: u32 },
    /// A cross marker.
    Cross { color: RGBColor },
    /// A triangle marker.
    Triangle { color: RGBColor },
    /// A filled patch with an edge.
    Patch { fill: RGBColor, edge: RGBColor },
}

/// One legend entry.
#[derive(Debug, Clone)]
pub(crate) struct LegendEntry {
    pub(crate) glyph: Glyph,
    pub(crate) label: String,
}

impl LegendEntry {
    pub(crate) fn new(glyph: Glyph, label: impl Into<String>) -> Self {
        Self {
            glyph,
            label: label.into(),
        }
    }
}

const GLYPH_W: i32 = 34;
const GLYPH_GAP: i32 = 8;
const ENTRY_GAP: i32 = 30;

/// The width of `text` in the legend's font, logical px.
fn legend_text_width(text: &str) -> i32 {
    (FONT, LEGEND_SIZE)
        .into_font()
        .box_size(text)
        .map_or(text.len() as i32 * 10, |(w, _)| w as i32)
}

/// One legend row: the entries with their x offsets (logical px), and its width.
type LegendRow = (Vec<(usize, i32)>, i32);

/// Lays the legend out in rows that fit `width` logical px (measured at logical size, so
/// every scale wraps the same way).
fn legend_rows(entries: &[LegendEntry], width: u32) -> Vec<LegendRow> {
    let mut rows: Vec<LegendRow> = vec![];
    let mut row: Vec<(usize, i32)> = vec![];
    let mut x = 0;
    for (i, e) in entries.iter().enumerate() {
        let ew = GLYPH_W + GLYPH_GAP + legend_text_width(&e.label);
        let start = if row.is_empty() { 0 } else { x + ENTRY_GAP };
        if !row.is_empty() && start + ew > width as i32 - 20 {
            rows.push((std::mem::take(&mut row), x));
            row.push((i, 0));
            x = ew;
        } else {
            row.push((i, start));
            x = start + ew;
        }
    }
    if !row.is_empty() {
        rows.push((row, x));
    }
    rows
}

/// The legend's height in logical px for `entries` on a strip `width` logical px wide.
pub(crate) fn legend_height(entries: &[LegendEntry], width: u32) -> u32 {
    legend_rows(entries, width).len() as u32 * LEGEND_ROW_H + 6
}

/// Draws the legend in a strip at the top of `area` (centred rows, matplotlib's
/// `fig.legend(loc="upper center")`) and returns the area below it.
pub(crate) fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    s: Scale,
) -> Result<DrawingArea<DB, Shift>, DrawError> {
    let width = area.dim_in_pixel().0 / s.0;
    let (strip, rest) = area.split_vertically(s.u(legend_height(entries, width)));
    let style = centered(
        text_style(s.f(LEGEND_SIZE), palette::INK),
        plotters::style::text_anchor::HPos::Left,
    );
    for (r, (row, row_w)) in legend_rows(entries, width).iter().enumerate() {
        let cy = s.i(r as i32 * LEGEND_ROW_H as i32 + LEGEND_ROW_H as i32 / 2 + 2);
        let left = (width as i32 - row_w) / 2;
        for &(i, dx) in row {
            let e = &entries[i];
            let x = s.i(left + dx);
            draw_glyph(&strip, e.glyph, x, cy, s)?;
            strip.draw_text(&e.label, &style, (x + s.i(GLYPH_W + GLYPH_GAP), cy))?;
        }
    }
    Ok(rest)
}

fn draw_glyph<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    glyph: Glyph,
    x: i32,
    cy: i32,
    s: Scale,
) -> Result<(), DrawError> {
    let gw = s.i(GLYPH_W);
    let mid = x + gw / 2;
    match glyph {
        Glyph::Line {
            color,
            width,
            dashed,
        } => {
            let style = color.stroke_width(s.u(width));
            if dashed {
                let mut a = x;
                while a < x + gw {
                    let b = (a + s.i(8)).min(x + gw);
                    area.draw(&PathElement::new(vec![(a, cy), (b, cy)], style))?;
                    a += s.i(13);
                }
            } else {
                area.draw(&PathElement::new(vec![(x, cy), (x + gw, cy)], style))?;
            }
        }
        Glyph::Dot { color, radius } => {
            area.draw(&Circle::new((mid, cy), s.u(radius), color.filled()))?;
        }
        Glyph::Ring { color, radius } => {
            area.draw(&Circle::new(
                (mid, cy),
                s.u(radius),
                color.stroke_width(s.u(2)),
            ))?;
        }
        Glyph::Cross { color } => {
            draw_cross_px(area, (mid, cy), 7, color, s)?;
        }
        Glyph::Triangle { color } => {
            draw_triangle_px(area, (mid, cy), 8, color, s)?;
        }
        Glyph::Patch { fill, edge } => {
            let rect = [(x + s.i(4), cy - s.i(8)), (x + gw - s.i(4), cy + s.i(8))];
            area.draw(&Rectangle::new(rect, fill.filled()))?;
            area.draw(&Rectangle::new(rect, edge.stroke_width(s.u(1))))?;
        }
    }
    Ok(())
}

/// An x-shaped cross of half-size `r` logical px at a (scaled) pixel position.
pub(crate) fn draw_cross_px<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    r: i32,
    color: RGBColor,
    s: Scale,
) -> Result<(), DrawError> {
    let r = s.i(r);
    let style = color.stroke_width(s.u(3));
    area.draw(&PathElement::new(
        vec![(x - r, y - r), (x + r, y + r)],
        style,
    ))?;
    area.draw(&PathElement::new(
        vec![(x - r, y + r), (x + r, y - r)],
        style,
    ))?;
    Ok(())
}

/// An upward filled triangle of half-size `r` logical px at a (scaled) pixel position.
pub(crate) fn draw_triangle_px<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    r: i32,
    color: RGBColor,
    s: Scale,
) -> Result<(), DrawError> {
    let r = s.i(r);
    area.draw(&Polygon::new(
        vec![(x, y - r), (x + r, y + r * 3 / 4), (x - r, y + r * 3 / 4)],
        color.filled(),
    ))?;
    Ok(())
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

/// Clips the segment `a`-`b` to the box `[x0, x1] x [y0, y1]` (Liang-Barsky).
pub(crate) fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    Some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

/// Clips a polyline of finite points to a box: the visible pieces.
pub(crate) fn clip_polyline(
    pts: &[(f64, f64)],
    xr: (f64, f64),
    yr: (f64, f64),
) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![];
    let mut cur: Vec<(f64, f64)> = vec![];
    if pts.len() == 1 {
        let p = pts[0];
        if p.0 >= xr.0 && p.0 <= xr.1 && p.1 >= yr.0 && p.1 <= yr.1 {
            out.push(vec![p]);
        }
        return out;
    }
    for w in pts.windows(2) {
        match clip_segment(w[0], w[1], xr, yr) {
            Some((a, b)) => {
                if cur.is_empty() {
                    cur.push(a);
                } else if cur.last() != Some(&a) {
                    out.push(std::mem::take(&mut cur));
                    cur.push(a);
                }
                cur.push(b);
            }
            None => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Draws a box around a chart's plotting area (matplotlib's axes frame).
pub(crate) fn frame_box<DB: DrawingBackend, CT: plotters::coord::CoordTranslate>(
    plot: &DrawingArea<DB, CT>,
    s: Scale,
) -> Result<(), DrawError> {
    let area = plot.strip_coord_spec();
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    for k in 0..s.i(1) {
        area.draw(&Rectangle::new(
            [(k, k), (w - 1 - k, h - 1 - k)],
            palette::INK.stroke_width(1),
        ))?;
    }
    Ok(())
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

/// A chart with linear f64 axes.
pub(crate) type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Builds one time-series panel with the report's mesh: `x_desc` only on the bottom panel.
pub(crate) fn time_panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    xr: (f64, f64),
    yr: (f64, f64),
    x_desc: Option<&str>,
    y_desc: &str,
    s: Scale,
) -> Result<Chart<'a, DB>, DrawError> {
    let (xr, yr) = (sane_range(xr), sane_range(yr));
    let mut chart =
        panel_builder(area, x_desc.is_some(), s).build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    let fmt = |v: &f64| fmt_sig(*v, 4);
    style_mesh(&mut chart, x_desc, y_desc, s, &fmt, 6)?;
    Ok(chart)
}

/// The chart builder of a time-series panel (margins and label areas, scaled).
pub(crate) fn panel_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    bottom: bool,
    s: Scale,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.margin_top(s.u(6))
        .margin_left(s.u(10))
        .margin_right(s.u(30))
        .margin_bottom(s.u(4))
        .x_label_area_size(s.u(if bottom { 60 } else { 34 }))
        .y_label_area_size(s.u(Y_LABEL_AREA));
    b
}

/// Draws polylines (already split into runs) with a solid style.
///
/// Lines wider than a pixel are drawn as one quad per segment with round joins, instead
/// of plotters' single outline polygon, which leaves stray edges where a path doubles
/// back on itself (a robot reversing, or jittering in place).
pub(crate) fn lines<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    runs: Vec<Vec<(f64, f64)>>,
    style: ShapeStyle,
) -> Result<(), DrawError> {
    if style.stroke_width <= 1 {
        for run in runs {
            chart.draw_series(LineSeries::new(run, style))?;
        }
        return Ok(());
    }
    let area = chart.plotting_area().strip_coord_spec();
    let base = area.get_base_pixel();
    for run in runs {
        let mut px: Vec<(i32, i32)> = Vec::with_capacity(run.len());
        for p in &run {
            let b = chart.backend_coord(p);
            let q = (b.0 - base.0, b.1 - base.1);
            if px.last() != Some(&q) {
                px.push(q);
            }
        }
        thick_polyline(&area, &px, style)?;
    }
    Ok(())
}

/// A polyline in pixel coordinates, `style.stroke_width` wide, with round joins and caps.
pub(crate) fn thick_polyline<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    px: &[(i32, i32)],
    style: ShapeStyle,
) -> Result<(), DrawError> {
    let half = f64::from(style.stroke_width) / 2.0;
    let fill = ShapeStyle {
        color: style.color,
        filled: true,
        stroke_width: 1,
    };
    for w in px.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
        let len = (dx * dx + dy * dy).sqrt();
        if len == 0.0 {
            continue;
        }
        let (nx, ny) = (-dy / len * half, dx / len * half);
        let at = |p: (i32, i32), s: f64| {
            (
                (f64::from(p.0) + s * nx).round() as i32,
                (f64::from(p.1) + s * ny).round() as i32,
            )
        };
        area.draw(&Polygon::new(
            vec![at(a, 1.0), at(b, 1.0), at(b, -1.0), at(a, -1.0)],
            fill,
        ))?;
    }
    let r = (half - 0.25).max(0.5).round() as u32;
    if style.stroke_width >= 3 {
        for &p in px {
            area.draw(&Circle::new(p, r, fill))?;
        }
    }
    Ok(())
}

/// Draws polylines (already split into runs) dashed: 9 px on, 6 px off (logical), the
/// pattern running on across vertices; wide dashes are drawn like [`lines`].
pub(crate) fn dashed_lines<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    runs: Vec<Vec<(f64, f64)>>,
    style: ShapeStyle,
    s: Scale,
) -> Result<(), DrawError> {
    let area = chart.plotting_area().strip_coord_spec();
    let base = area.get_base_pixel();
    let (on, off) = (s.f(9.0), s.f(6.0));
    // Only what is inside the chart: a point far outside would make a dash pattern
    // billions of pixels long.
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let runs: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .flat_map(|r| clip_polyline(r, (xr.start, xr.end), (yr.start, yr.end)))
        .collect();
    let flush = |dash: &[(f64, f64)]| -> Result<(), DrawError> {
        let mut px: Vec<(i32, i32)> = Vec::with_capacity(dash.len());
        for p in dash {
            let q = (p.0.round() as i32, p.1.round() as i32);
            if px.last() != Some(&q) {
                px.push(q);
            }
        }
        if px.len() < 2 {
            return Ok(());
        }
        if style.stroke_width <= 1 {
            area.draw(&PathElement::new(px, style))?;
            Ok(())
        } else {
            thick_polyline(&area, &px, style)
        }
    };
    for run in runs {
        let pts: Vec<(f64, f64)> = run
            .iter()
            .map(|p| {
                let b = chart.backend_coord(p);
                (f64::from(b.0 - base.0), f64::from(b.1 - base.1))
            })
            .collect();
        let Some(&first) = pts.first() else {
            continue;
        };
        let mut drawing = true;
        let mut left = on;
        let mut dash = vec![first];
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let len = (dx * dx + dy * dy).sqrt();
            if len == 0.0 {
                continue;
            }
            let (ux, uy) = (dx / len, dy / len);
            let mut pos = a;
            let mut rest = len;
            while rest > 1e-9 {
                let step = left.min(rest);
                pos = (pos.0 + ux * step, pos.1 + uy * step);
                if drawing {
                    dash.push(pos);
                }
                left -= step;
                rest -= step;
                if left <= 1e-9 {
                    if drawing {
                        flush(&dash)?;
                        dash.clear();
                    } else {
                        dash = vec![pos];
                    }
                    drawing = !drawing;
                    left = if drawing { on } else { off };
                }
            }
        }
        if drawing {
            flush(&dash)?;
        }
    }
    Ok(())
}

/// Draws round markers of `radius` logical px at the finite points.
pub(crate) fn dots<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pts: impl IntoIterator<Item = (f64, f64)>,
    radius: u32,
    color: RGBColor,
    s: Scale,
) -> Result<(), DrawError> {
    let radius = s.u(radius);
    let pts: Vec<(f64, f64)> = pts
        .into_iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    chart.draw_series(
        pts.into_iter()
            .map(|p| Circle::new(p, radius, color.filled())),
    )?;
    Ok(())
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

/// The mesh every chart uses: major grid, tick labels, axis descriptions, a frame.
pub(crate) fn style_mesh<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    x_desc: Option<&str>,
    y_desc: &str,
    s: Scale,
    y_fmt: &dyn Fn(&f64) -> String,
    y_labels: usize,
) -> Result<(), DrawError>
where
    DB: DrawingBackend,
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let fmt = |v: &f64| fmt_sig(*v, 4);
    let mut mesh = chart.configure_mesh();
    mesh.bold_line_style(palette::GRID.stroke_width(s.u(1)))
        .light_line_style(palette::GRID_LIGHT.stroke_width(s.u(1)))
        .axis_style(palette::INK.stroke_width(s.u(1)))
        .label_style(text_style(s.f(LABEL_SIZE), palette::INK))
        .axis_desc_style(text_style(s.f(DESC_SIZE), palette::INK))
        .set_all_tick_mark_size(s.u(5))
        .x_labels(10)
        .y_labels(y_labels)
        .max_light_lines(0)
        .x_label_formatter(&fmt)
        .y_label_formatter(y_fmt)
        .y_desc(y_desc);
    if let Some(x) = x_desc {
        mesh.x_desc(x);
    }
    mesh.draw()?;
    frame_box(chart.plotting_area(), s)?;
    Ok(())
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
