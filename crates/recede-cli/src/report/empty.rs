//! The report of a run of zero steps (the start already within the goal tolerance): every
//! figure and the animation are a panel that says so, and the page carries the same note,
//! so that such a run, a success, gets a complete report like any other.

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::RunSummary;

use super::common::{self, palette, DrawError, Scale};
use super::{html, Artifact, ReportContext, ReportError, ANIMATION_FILE, FIGURES, PAGE_FILE};

/// Pixel size of each panel.
pub const SIZE: (u32, u32) = (800, 240);

/// What the panels and the page say.
pub fn note(ctx: &ReportContext) -> String {
    format!(
        "No steps: the start is already within the goal tolerance of the goal [{}, {}, {}], \
         so the run ended before its first step.",
        common::fmt_sig(ctx.goal[0], 6),
        common::fmt_sig(ctx.goal[1], 6),
        common::fmt_sig(ctx.goal[2], 6)
    )
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    lines: &[String],
    s: Scale,
) -> Result<(), DrawError> {
    root.fill(&palette::PAPER)?;
    let rest = common::title(root, title, s)?;
    let (w, h) = rest.dim_in_pixel();
    let style =
        common::text_style(s.f(17.0), palette::INK).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ));
    let gap = s.i(26);
    let top = h as i32 / 2 - gap * (lines.len() as i32 - 1) / 2;
    for (i, line) in lines.iter().enumerate() {
        rest.draw_text(line, &style, (w as i32 / 2, top + gap * i as i32))?;
    }
    root.present()?;
    Ok(())
}

/// The note broken into lines of at most about 70 characters.
fn wrap(text: &str) -> Vec<String> {
    let mut lines = vec![String::new()];
    for word in text.split_whitespace() {
        let last = lines.last_mut().expect("one line at least");
        if !last.is_empty() && last.len() + word.len() > 70 {
            lines.push(word.to_string());
        } else {
            if !last.is_empty() {
                last.push(' ');
            }
            last.push_str(word);
        }
    }
    lines
}

fn draw_error(figure: &str) -> impl Fn(DrawError) -> ReportError + '_ {
    move |e| ReportError::Draw {
        figure: figure.to_string(),
        message: e.0,
    }
}

/// The panel as RGB pixels.
fn rgb(title: &str, lines: &[String]) -> Result<Vec<u8>, ReportError> {
    let (w, h) = SIZE;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root, title, lines, Scale(1)).map_err(draw_error(title))?;
    }
    Ok(buf)
}

/// Every file of the report of a zero-step run, in the order of
/// [`super::render_report`]: each figure (PNG, SVG), the animation, the page.
pub fn render(ctx: &ReportContext, summary: &RunSummary) -> Result<Vec<Artifact>, ReportError> {
    common::ensure_font()?;
    let lines = wrap(&note(ctx));
    let (w, h) = SIZE;
    let mut out = Vec::new();
    for name in FIGURES.iter().filter(|f| f.applies(ctx)).map(|f| f.name) {
        let title = format!("{}: {name}", ctx.scenario_name);
        let pixels = rgb(&title, &lines)?;
        let png = super::encode::png_rgb(&pixels, w, h).map_err(|message| ReportError::Encode {
            file: format!("{name}.png"),
            message,
        })?;
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
            draw(&root, &title, &lines, Scale(1)).map_err(draw_error(name))?;
        }
        out.push(Artifact {
            file_name: format!("{name}.png"),
            bytes: png,
        });
        out.push(Artifact {
            file_name: format!("{name}.svg"),
            bytes: svg.into_bytes(),
        });
    }
    if ctx.pose.is_some() {
        let pixels = rgb(&format!("{}: animation", ctx.scenario_name), &lines)?;
        let encode_error = |e: gif::EncodingError| ReportError::Encode {
            file: ANIMATION_FILE.to_string(),
            message: e.to_string(),
        };
        let mut gif_bytes = Vec::new();
        {
            let (w16, h16) = (w as u16, h as u16);
            let mut enc = gif::Encoder::new(&mut gif_bytes, w16, h16, &[]).map_err(encode_error)?;
            let frame = gif::Frame::from_rgb_speed(w16, h16, &pixels, 10);
            enc.write_frame(&frame).map_err(encode_error)?;
        }
        out.push(Artifact {
            file_name: ANIMATION_FILE.to_string(),
            bytes: gif_bytes,
        });
    }
    let mut page_ctx = ctx.clone();
    page_ctx.summary_rows.insert(0, ("steps".into(), note(ctx)));
    let page = html::render_page(&page_ctx, summary, &out);
    out.push(Artifact {
        file_name: PAGE_FILE.to_string(),
        bytes: page.into_bytes(),
    });
    Ok(out)
}
