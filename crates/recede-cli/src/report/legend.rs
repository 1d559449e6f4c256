//! The legend strip (matplotlib's `fig.legend(loc="upper center")`) and the marker glyphs
//! the figures and their legends share.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::common::{centered, text_style, DrawError, Scale, FONT, LEGEND_ROW_H, LEGEND_SIZE};
use super::palette;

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
