//! Drawing on a canvas: bitmaps and their supersampling, clipped solid and dashed
//! polylines, round markers.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::axes::Chart;
use super::common::{ensure_font, DrawError, Scale};
use super::palette;
use super::ReportError;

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
