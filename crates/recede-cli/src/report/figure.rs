//! The [`Figure`] trait every figure implements, its registry entry ([`FigureEntry`]) and
//! the one driver that renders any figure as PNG (supersampled) or SVG.

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::StepRecord;

use super::common::{downsample, draw_bitmap, ensure_font, DrawError, Scale, SUPERSAMPLE};
use super::{encode, palette, validate, ReportContext, ReportError};

/// A figure of the report: its file stem, page heading and caption, whether it applies to a
/// run, its size, and how it draws itself on any plotters backend.
pub(crate) trait Figure {
    /// File stem (`sensor`, `states`, ...).
    const NAME: &'static str;
    /// The page's heading for it.
    const HEADING: &'static str;
    /// The page's caption for it.
    fn caption(ctx: &ReportContext) -> String;
    /// Whether the run has this figure (default: always).
    fn applies(_ctx: &ReportContext) -> bool {
        true
    }
    /// Pixel size `(width, height)` of the output image.
    fn size(ctx: &ReportContext, steps: &[StepRecord]) -> Result<(u32, u32), ReportError>;
    /// Draws the whole figure on `root` (already filled white), whose size is
    /// [`Figure::size`] times `s`.
    fn draw<DB: DrawingBackend>(
        ctx: &ReportContext,
        steps: &[StepRecord],
        root: &DrawingArea<DB, Shift>,
        s: Scale,
    ) -> Result<(), DrawError>;
}

/// Renders figure `F` as PNG bytes.
fn render_png<F: Figure>(
    ctx: &ReportContext,
    steps: &[StepRecord],
) -> Result<Vec<u8>, ReportError> {
    validate(ctx, steps)?;
    let (w, h) = F::size(ctx, steps)?;
    let s = Scale(SUPERSAMPLE);
    let big = draw_bitmap((w, h), s, F::NAME, |root| F::draw(ctx, steps, root, s))?;
    let rgb = downsample(&big, w, h, SUPERSAMPLE);
    encode::png_rgb(&rgb, w, h).map_err(|message| ReportError::Encode {
        file: format!("{}.png", F::NAME),
        message,
    })
}

/// Renders figure `F` as SVG text.
fn render_svg<F: Figure>(ctx: &ReportContext, steps: &[StepRecord]) -> Result<String, ReportError> {
    validate(ctx, steps)?;
    ensure_font()?;
    let (w, h) = F::size(ctx, steps)?;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (w, h)).into_drawing_area();
        let drawn = root
            .fill(&palette::PAPER)
            .map_err(DrawError::from)
            .and_then(|()| F::draw(ctx, steps, &root, Scale(1)))
            .and_then(|()| root.present().map_err(DrawError::from));
        drawn.map_err(|e| ReportError::Draw {
            figure: F::NAME.to_string(),
            message: e.0,
        })?;
    }
    Ok(out)
}

type Png = fn(&ReportContext, &[StepRecord]) -> Result<Vec<u8>, ReportError>;
type Svg = fn(&ReportContext, &[StepRecord]) -> Result<String, ReportError>;

/// One figure in the registry ([`super::FIGURES`]).
#[derive(Clone, Copy)]
pub struct FigureEntry {
    /// File stem: the figure is written as `NAME.png` and `NAME.svg`.
    pub name: &'static str,
    /// The page's heading for it.
    pub heading: &'static str,
    caption: fn(&ReportContext) -> String,
    applies: fn(&ReportContext) -> bool,
    png: Png,
    svg: Svg,
}

impl std::fmt::Debug for FigureEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FigureEntry")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl FigureEntry {
    /// The entry of figure `F`.
    pub(crate) const fn of<F: Figure>() -> Self {
        Self {
            name: F::NAME,
            heading: F::HEADING,
            caption: F::caption,
            applies: F::applies,
            png: render_png::<F>,
            svg: render_svg::<F>,
        }
    }

    /// The page's caption for this run.
    pub fn caption(&self, ctx: &ReportContext) -> String {
        (self.caption)(ctx)
    }

    /// Whether the run has this figure (the path figure needs a planar pose).
    pub fn applies(&self, ctx: &ReportContext) -> bool {
        (self.applies)(ctx)
    }

    /// Renders the figure as PNG bytes.
    ///
    /// # Errors
    ///
    /// [`ReportError::NoSteps`] for an empty run, [`ReportError::InvalidContext`] for a `dt`
    /// that is not a positive number, [`ReportError::Draw`] or [`ReportError::Encode`] if
    /// drawing or encoding fails.
    pub fn png(&self, ctx: &ReportContext, steps: &[StepRecord]) -> Result<Vec<u8>, ReportError> {
        (self.png)(ctx, steps)
    }

    /// Renders the figure as SVG text (errors as for [`FigureEntry::png`]).
    pub fn svg(&self, ctx: &ReportContext, steps: &[StepRecord]) -> Result<String, ReportError> {
        (self.svg)(ctx, steps)
    }
}
