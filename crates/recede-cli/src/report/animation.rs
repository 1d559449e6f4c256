//! `animation.gif`: the run step by step in the plane, for a model with a planar pose: the
//! robot's body (a disc of its diameter with a heading mark, or a car with its front
//! wheels steered) at its ground-truth pose, the goal, obstacles, the landmarks,
//! the tracking reference, the path so far (truth and estimate) and, at every frame, the
//! MPC's predicted horizon from that step.
//!
//! Playback follows the scenario's time step: runs of at most [`MAX_FRAMES`] steps get one
//! frame per step with a delay of `dt`; longer runs get one frame every `stride` steps
//! (the smallest stride that keeps the count within [`MAX_FRAMES`]) with a delay of
//! `stride * dt`. The last step always has a frame, with the delay to it shortened to
//! match, and it is held for [`FINAL_HOLD_CS`] before the loop restarts. GIF delays are
//! whole hundredths of a second, so delays are rounded to them; a `dt` under 0.02 s (which
//! browsers would slow to 0.1 s) gets a stride that makes the delay at least 0.02 s. See
//! [`frame_plan`].
//!
//! Frames use one fixed palette and, after the first, hold only the rectangle that changed,
//! with unchanged pixels transparent, so the file stays small and its bytes depend only on
//! the input.

use std::borrow::Cow;

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use super::common::{self, palette, DrawError, Glyph, LegendEntry, Scale, SUPERSAMPLE};
use super::encode::{FixedPalette, TRANSPARENT};
use super::plane::{self, PlotGeometry};
use super::{validate, ReportContext, ReportError, ANIMATION_FILE};

/// Frame width in pixels; the height follows the plane's aspect ratio.
pub const WIDTH: u32 = 720;
/// The most frames an animation has.
pub const MAX_FRAMES: usize = 200;
/// How long the last frame is held before the loop restarts, 1/100 s.
pub const FINAL_HOLD_CS: u16 = 150;

const PAD: f64 = 0.06;
const MIN_PLOT_HEIGHT: u32 = 300;
const MAX_PLOT_HEIGHT: u32 = 640;

/// Which steps get a frame, and each frame's delay.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePlan {
    /// Steps between consecutive frames (the last gap may be shorter).
    pub stride: usize,
    /// The step index shown by each frame, increasing, ending at the last step.
    pub steps: Vec<usize>,
    /// Each frame's delay in 1/100 s (the last one is [`FINAL_HOLD_CS`]).
    pub delays_cs: Vec<u16>,
}

/// Plans the frames of a run of `n_steps` steps of `dt` seconds (see the module docs).
pub fn frame_plan(n_steps: usize, dt: f64) -> FramePlan {
    if n_steps == 0 {
        return FramePlan {
            stride: 1,
            steps: vec![],
            delays_cs: vec![],
        };
    }
    let last = n_steps - 1;
    let cap = MAX_FRAMES - 1;
    let mut stride = last.div_ceil(cap).max(1);
    if dt.is_finite() && dt > 0.0 {
        // At least 2/100 s a frame.
        let min_stride = (0.02 / dt - 1e-9).ceil().max(1.0);
        if min_stride < n_steps as f64 {
            stride = stride.max(min_stride as usize);
        } else {
            stride = stride.max(last.max(1));
        }
    }
    let mut steps: Vec<usize> = (0..last).step_by(stride).collect();
    steps.push(last);
    let delays_cs = steps
        .windows(2)
        .map(|w| {
            let cs = ((w[1] - w[0]) as f64 * dt * 100.0).round();
            if cs.is_finite() {
                cs.clamp(2.0, f64::from(u16::MAX)) as u16
            } else {
                10
            }
        })
        .chain(std::iter::once(FINAL_HOLD_CS))
        .collect();
    FramePlan {
        stride,
        steps,
        delays_cs,
    }
}

struct Layout {
    size: (u32, u32),
    entries: Vec<LegendEntry>,
    content: ((f64, f64), (f64, f64)),
}

fn layout(ctx: &ReportContext, steps: &[StepRecord]) -> Result<Layout, ReportError> {
    let mut entries = vec![
        LegendEntry::new(
            Glyph::Patch {
                fill: palette::ROBOT,
                edge: palette::TRUTH,
            },
            "robot",
        ),
        LegendEntry::new(
            Glyph::Line {
                color: palette::TRUTH,
                width: 2,
                dashed: false,
            },
            "path so far",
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
            Glyph::Line {
                color: palette::PREDICTED,
                width: 2,
                dashed: false,
            },
            "MPC prediction",
        ),
    ];
    entries.extend(plane::scene_legend(ctx));
    let c = plane::content_box(ctx, steps, true);
    let span = (c.0 .1 - c.0 .0).max(c.1 .1 - c.1 .0);
    let r = plane::body_reach(ctx, span);
    let content = ((c.0 .0 - r, c.0 .1 + r), (c.1 .0 - r, c.1 .1 + r));
    let legend_h = plane::measure_legend(&entries, WIDTH)?;
    let pw = WIDTH - plane::MARGIN_LEFT - plane::MARGIN_RIGHT - plane::Y_LABEL_AREA;
    let ph = plane::plot_height(content, PAD, pw, (MIN_PLOT_HEIGHT, MAX_PLOT_HEIGHT));
    let h = common::TITLE_H
        + legend_h
        + plane::MARGIN_TOP
        + plane::MARGIN_BOTTOM
        + plane::X_LABEL_AREA
        + ph;
    Ok(Layout {
        size: (WIDTH, h),
        entries,
        content,
    })
}

/// The frame's areas: title strip, legend strip, plot.
type Areas<DB> = (
    DrawingArea<DB, Shift>,
    DrawingArea<DB, Shift>,
    DrawingArea<DB, Shift>,
);

fn areas<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, lay: &Layout, s: Scale) -> Areas<DB> {
    let (title, rest) = root.split_vertically(s.u(common::TITLE_H));
    let h = common::legend_height(&lay.entries, lay.size.0);
    let (legend, plot) = rest.split_vertically(s.u(h));
    (title, legend, plot)
}

/// Draws what every frame shares: legend, axes, obstacles, reference, sensor, goal.
fn draw_background<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    ctx: &ReportContext,
    lay: &Layout,
    s: Scale,
) -> Result<(), DrawError> {
    let (_, legend, plot) = areas(root, lay, s);
    common::legend(&legend, &lay.entries, s)?;
    let mut chart = plane::plane_chart(&plot, lay.content, PAD, s)?;
    plane::draw_scene(&mut chart, ctx, s)?;
    Ok(())
}

/// Draws one frame's moving parts over the background.
fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    ctx: &ReportContext,
    steps: &[StepRecord],
    lay: &Layout,
    k: usize,
    s: Scale,
) -> Result<(), DrawError> {
    let (title, _, plot) = areas(root, lay, s);
    let mut chart = plane::plane_chart(&plot, lay.content, PAD, s)?;
    let xr = chart.x_range();
    let yr = chart.y_range();
    let view = ((xr.start, xr.end), (yr.start, yr.end));
    let upto = &steps[..=k];
    let est: Vec<(f64, f64)> = upto.iter().map(|p| ctx.xy(&p.estimate)).collect();
    let truth: Vec<(f64, f64)> = upto.iter().map(|p| ctx.xy(&p.truth)).collect();
    let clip = |pts: Vec<(f64, f64)>| -> Vec<Vec<(f64, f64)>> {
        common::finite_runs(pts, None)
            .iter()
            .flat_map(|run| common::clip_polyline(run, view.0, view.1))
            .collect()
    };
    common::lines(&mut chart, clip(truth), palette::TRUTH.stroke_width(s.u(2)))?;
    common::dashed_lines(
        &mut chart,
        clip(est),
        palette::ESTIMATE.stroke_width(s.u(2)),
        s,
    )?;
    let span = (xr.end - xr.start).max(yr.end - yr.start);
    let r = plane::robot_radius(ctx, span);
    plane::draw_body(
        &mut chart,
        ctx,
        &steps[k].truth,
        r,
        Some(palette::ROBOT),
        palette::TRUTH,
        s,
    )?;
    // The plan goes on top of the robot: it starts at the estimate, under the body.
    let pred: Vec<(f64, f64)> = steps[k].predicted.iter().map(|p| ctx.xy(p)).collect();
    common::lines(
        &mut chart,
        clip(pred.clone()),
        palette::PREDICTED.stroke_width(s.u(2)),
    )?;
    common::dots(
        &mut chart,
        pred.into_iter().filter(|p| plane::inside(*p, view)),
        3,
        palette::PREDICTED,
        s,
    )?;
    let text = format!(
        "{}   t = {:.2} s   step {} of {}",
        ctx.scenario_name,
        steps[k].t,
        k + 1,
        steps.len()
    );
    common::title_text(&title, &text, common::TITLE_SIZE * 0.85, s)?;
    Ok(())
}

fn draw_err(e: DrawError) -> ReportError {
    ReportError::Draw {
        figure: "animation".to_string(),
        message: e.0,
    }
}

/// The pixel size `(width, height)` of the animation's frames.
///
/// # Errors
///
/// [`ReportError::NoSteps`] for an empty run, [`ReportError::InvalidContext`] for a `dt`
/// that is not a positive number, [`ReportError::Draw`] or [`ReportError::Encode`] if drawing
/// or encoding fails.
pub fn frame_size(ctx: &ReportContext, steps: &[StepRecord]) -> Result<(u32, u32), ReportError> {
    validate(ctx, steps)?;
    Ok(layout(ctx, steps)?.size)
}

/// Where the plane sits in every frame, and what it shows.
pub fn geometry(ctx: &ReportContext, steps: &[StepRecord]) -> Result<PlotGeometry, ReportError> {
    validate(ctx, steps)?;
    let lay = layout(ctx, steps)?;
    let mut svg = String::new();
    let root = SVGBackend::with_string(&mut svg, lay.size).into_drawing_area();
    let (_, _, plot) = areas(&root, &lay, Scale(1));
    let chart = plane::plane_chart(&plot, lay.content, PAD, Scale(1)).map_err(draw_err)?;
    Ok(plane::chart_geometry(&chart, lay.size))
}

/// Renders one frame (the one showing step `k`) as RGB pixels, 3 bytes a pixel.
///
/// # Errors
///
/// [`ReportError::NoSteps`] for an empty run, [`ReportError::InvalidContext`] for a `dt`
/// that is not a positive number, [`ReportError::Draw`] or [`ReportError::Encode`] if drawing
/// or encoding fails.
pub fn render_frame_rgb(
    ctx: &ReportContext,
    steps: &[StepRecord],
    k: usize,
) -> Result<Vec<u8>, ReportError> {
    validate(ctx, steps)?;
    if k >= steps.len() {
        return Err(ReportError::InvalidContext(format!(
            "frame for step {k} of a run of {} steps",
            steps.len()
        )));
    }
    let lay = layout(ctx, steps)?;
    let bg = background(ctx, &lay)?;
    let mut big = bg.clone();
    frame(&mut big, &bg, ctx, steps, &lay, k)
}

/// The supersampled background every frame starts from.
fn background(ctx: &ReportContext, lay: &Layout) -> Result<Vec<u8>, ReportError> {
    let s = Scale(SUPERSAMPLE);
    common::draw_bitmap(lay.size, s, "animation", |root| {
        draw_background(root, ctx, lay, s)
    })
}

/// Draws frame `k` into `big` (overwritten with `bg` first), supersampled.
fn draw_big(
    big: &mut [u8],
    bg: &[u8],
    ctx: &ReportContext,
    steps: &[StepRecord],
    lay: &Layout,
    k: usize,
) -> Result<(), ReportError> {
    let s = Scale(SUPERSAMPLE);
    big.copy_from_slice(bg);
    let root =
        BitMapBackend::with_buffer(big, (s.u(lay.size.0), s.u(lay.size.1))).into_drawing_area();
    draw_frame(&root, ctx, steps, lay, k, s).map_err(draw_err)?;
    root.present().map_err(|e| draw_err(e.into()))?;
    Ok(())
}

/// Draws frame `k` and returns it downsampled.
fn frame(
    big: &mut [u8],
    bg: &[u8],
    ctx: &ReportContext,
    steps: &[StepRecord],
    lay: &Layout,
    k: usize,
) -> Result<Vec<u8>, ReportError> {
    draw_big(big, bg, ctx, steps, lay, k)?;
    Ok(common::downsample(big, lay.size.0, lay.size.1, SUPERSAMPLE))
}

/// The smallest rectangle `(left, top, width, height)` where two RGB frames differ.
fn changed_rect(a: &[u8], b: &[u8], w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let row = w * 3;
    let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
    for y in 0..h {
        let ra = &a[y * row..(y + 1) * row];
        let rb = &b[y * row..(y + 1) * row];
        if ra == rb {
            continue;
        }
        let first = (0..w).find(|&x| ra[3 * x..3 * x + 3] != rb[3 * x..3 * x + 3]);
        let last = (0..w)
            .rev()
            .find(|&x| ra[3 * x..3 * x + 3] != rb[3 * x..3 * x + 3]);
        if let (Some(f), Some(l)) = (first, last) {
            x0 = x0.min(f);
            x1 = x1.max(l);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    (x0 != usize::MAX).then(|| (x0, y0, x1 - x0 + 1, y1 - y0 + 1))
}

/// Renders the animation as GIF bytes (see the module docs for its timing).
///
/// # Errors
///
/// [`ReportError::NoSteps`] for an empty run, [`ReportError::InvalidContext`] for a `dt`
/// that is not a positive number, [`ReportError::Draw`] or [`ReportError::Encode`] if drawing
/// or encoding fails.
pub fn render_gif(ctx: &ReportContext, steps: &[StepRecord]) -> Result<Vec<u8>, ReportError> {
    validate(ctx, steps)?;
    let lay = layout(ctx, steps)?;
    let (w, h) = lay.size;
    let (wu, hu) = (w as usize, h as usize);
    let enc_err = |e: gif::EncodingError| ReportError::Encode {
        file: ANIMATION_FILE.to_string(),
        message: e.to_string(),
    };
    let too_big = || ReportError::Encode {
        file: ANIMATION_FILE.to_string(),
        message: format!("frame of {w} x {h} px is too large for a GIF"),
    };
    let w16 = u16::try_from(w).map_err(|_| too_big())?;
    let h16 = u16::try_from(h).map_err(|_| too_big())?;
    let plan = frame_plan(steps.len(), ctx.dt);
    let mut pal = FixedPalette::new();
    let bg = background(ctx, &lay)?;
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w16, h16, &pal.bytes()).map_err(enc_err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(enc_err)?;
        // Only the rectangle where the supersampled frame changed is downsampled and
        // encoded; `small` holds the composited frame as a viewer shows it.
        let ss = SUPERSAMPLE as usize;
        let (bw, bh) = (wu * ss, hu * ss);
        let mut small = vec![255u8; wu * hu * 3];
        let mut prev_big: Option<Vec<u8>> = None;
        let mut big = bg.clone();
        for (&k, &delay) in plan.steps.iter().zip(&plan.delays_cs) {
            draw_big(&mut big, &bg, ctx, steps, &lay, k)?;
            let first = prev_big.is_none();
            let rect = match &prev_big {
                None => Some((0, 0, wu, hu)),
                Some(p) => changed_rect(p, &big, bw, bh).map(|(x, y, rw, rh)| {
                    let (x0, y0) = (x / ss, y / ss);
                    let (x1, y1) = ((x + rw).div_ceil(ss), (y + rh).div_ceil(ss));
                    (x0, y0, x1 - x0, y1 - y0)
                }),
            };
            // An unchanged frame still needs a (1 x 1) image to carry its delay.
            let (x, y, fw, fh) = rect.unwrap_or((0, 0, 1, 1));
            let fresh = common::downsample_rect(&big, wu, SUPERSAMPLE, (x, y, fw, fh));
            let mut idx = Vec::with_capacity(fw * fh);
            for row in 0..fh {
                let new_row = &fresh[row * fw * 3..(row + 1) * fw * 3];
                let span = ((y + row) * wu + x) * 3..((y + row) * wu + x + fw) * 3;
                if first {
                    pal.push_row(new_row, None, &mut idx);
                } else {
                    pal.push_row(new_row, Some(&small[span.clone()]), &mut idx);
                }
                small[span].copy_from_slice(new_row);
            }
            let frame = gif::Frame {
                delay,
                dispose: gif::DisposalMethod::Keep,
                left: x as u16,
                top: y as u16,
                width: fw as u16,
                height: fh as u16,
                transparent: (!first).then_some(TRANSPARENT),
                buffer: Cow::Owned(idx),
                ..gif::Frame::default()
            };
            enc.write_frame(&frame).map_err(enc_err)?;
            match &mut prev_big {
                Some(p) => std::mem::swap(p, &mut big),
                None => prev_big = Some(big.clone()),
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_frame_per_step_for_short_runs() {
        let p = frame_plan(100, 0.1);
        assert_eq!(p.stride, 1);
        assert_eq!(p.steps, (0..100).collect::<Vec<_>>());
        assert!(p.delays_cs[..99].iter().all(|&d| d == 10));
        assert_eq!(p.delays_cs[99], FINAL_HOLD_CS);
    }

    #[test]
    fn long_runs_are_strided_and_capped() {
        let p = frame_plan(400, 0.1);
        assert!(p.steps.len() <= MAX_FRAMES);
        assert_eq!(p.stride, 3);
        assert_eq!(*p.steps.last().unwrap(), 399);
        assert_eq!(p.delays_cs[0], 30);
        // 399 = 3 * 133: the last gap is a whole stride.
        assert_eq!(p.steps.len(), 134);
        let p = frame_plan(1000, 0.05);
        assert!(p.steps.len() <= MAX_FRAMES);
        assert_eq!(p.stride, 6);
        assert_eq!(p.delays_cs[0], 30);
        // 999 = 6 * 166 + 3: the last gap is shorter, its delay too.
        assert_eq!(p.delays_cs[p.delays_cs.len() - 2], 15);
    }

    #[test]
    fn tiny_time_steps_keep_a_playable_delay() {
        let p = frame_plan(100, 0.005);
        assert_eq!(p.stride, 4);
        assert_eq!(p.delays_cs[0], 2);
        let p = frame_plan(1, 0.1);
        assert_eq!(p.steps, vec![0]);
        assert_eq!(p.delays_cs, vec![FINAL_HOLD_CS]);
    }

    #[test]
    fn changed_rect_finds_the_difference() {
        let a = vec![0u8; 4 * 3 * 3];
        let mut b = a.clone();
        assert_eq!(changed_rect(&a, &b, 4, 3), None);
        b[(4 + 2) * 3] = 9; // pixel (2, 1)
        b[(2 * 4 + 1) * 3 + 2] = 9; // pixel (1, 2)
        assert_eq!(changed_rect(&a, &b, 4, 3), Some((1, 1, 2, 2)));
    }
}
