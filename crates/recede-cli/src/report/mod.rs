//! Figures, an animation and a self-contained HTML page for one closed-loop run, for any
//! model and sensor list.
//!
//! Everything here reads only a [`ReportContext`] (what the scenario says: the record's
//! names, the planar pose, landmarks, obstacles, bounds), the run's [`StepRecord`]s and its
//! [`RunSummary`]. The figures are a registry, [`FIGURES`]; each is one file under
//! `figures/`, which implements the crate's `Figure` trait (name, heading, caption, size,
//! drawing), and one line in [`FIGURES`]. One generic driver renders each of them as PNG
//! and SVG:
//!
//! | file | what it shows | module |
//! |---|---|---|
//! | `sensor.png`, `.svg` | one panel per measurement channel: ground truth vs noisy measurement | [`figures::sensor`] |
//! | `states.png`, `.svg` | one panel per state: truth, estimate, the value a sensor gives directly (position from range-bearing or a fix), the estimator start | [`figures::states`] |
//! | `path.png`, `.svg` | the plane (models with a planar pose): paths, start, goal, landmarks, obstacles, tracking reference, the robot's body | [`figures::path`] |
//! | `controls.png`, `.svg` | commanded and applied control per input, with its bounds | [`figures::controls`] |
//! | `solve_times.png`, `.svg` | MPC and estimator solve time (log scale) and iterations per step | [`figures::solve_times`] |
//! | `animation.gif` | the robot (disc or car), its path so far and the MPC's predicted horizon (models with a planar pose) | [`animation`] |
//! | `index.html` | one file with the summary, every figure, the animation and the scenario TOML | [`html`] |
//!
//! Text is drawn with the bundled DejaVu Sans (through plotters' `ab_glyph` feature), so a
//! machine with no fonts and no fontconfig draws the same pixels. The same input gives the
//! same bytes. [`write_report`] renders everything in memory first and then writes each file
//! under a temporary name and renames it, `index.html` last, so a failure leaves no
//! half-written file under a final name.

use std::io;
use std::path::{Path, PathBuf};

use recede::sim::record::{RunSummary, StepRecord};

pub mod animation;
pub(crate) mod axes;
pub(crate) mod canvas;
pub(crate) mod common;
mod context;
pub mod empty;
pub(crate) mod encode;
pub(crate) mod figure;
pub mod from_scenario;
pub mod html;
pub(crate) mod legend;
pub mod plane;
pub mod units;

/// The figures, one file each.
pub mod figures {
    pub mod controls;
    pub mod path;
    pub mod sensor;
    pub mod solve_times;
    pub mod states;
}

pub use common::palette;
pub use context::{estimator_label, FromMeasurement, Obstacle, ReportContext, RobotShape};
pub use figure::FigureEntry;
pub use figures::{controls, path, sensor, solve_times, states};

/// Every figure of the report, in the order the page shows them.
///
/// Adding a figure touches one new file and two lines here: `figures/NAME.rs` (a unit
/// struct implementing the crate's `Figure` trait: `NAME`, `HEADING`, `caption`, `size`,
/// `draw`, and `applies` when it needs something such as a planar pose), its `pub mod`
/// line in [`figures`] and its line below. Rendering (PNG supersampled, SVG), writing, the
/// page's navigation, heading, caption and inlined image follow from the entry. Its test
/// goes in `tests/report_figures.rs`, which also checks that every entry here is tested.
pub const FIGURES: &[FigureEntry] = &[
    FigureEntry::of::<sensor::Sensor>(),
    FigureEntry::of::<states::States>(),
    FigureEntry::of::<path::PathFigure>(),
    FigureEntry::of::<controls::Controls>(),
    FigureEntry::of::<solve_times::SolveTimes>(),
];

/// The registry entry of the figure with file stem `name`.
pub fn figure(name: &str) -> Option<&'static FigureEntry> {
    FIGURES.iter().find(|f| f.name == name)
}

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The run has no steps.
    #[error("nothing to report: the run has no steps")]
    NoSteps,
    /// The context is not usable (e.g. a sample time that is not a positive number).
    #[error("invalid report context: {0}")]
    InvalidContext(String),
    /// The bundled font could not be loaded.
    #[error("the bundled font could not be loaded")]
    Font,
    /// Drawing a figure failed.
    #[error("drawing the {figure} figure failed: {message}")]
    Draw {
        /// Which figure.
        figure: String,
        /// What plotters said.
        message: String,
    },
    /// Encoding an image failed.
    #[error("encoding {file} failed: {message}")]
    Encode {
        /// Which file.
        file: String,
        /// What the encoder said.
        message: String,
    },
    /// Writing a file failed.
    #[error("writing {}: {source}", path.display())]
    Io {
        /// The file (or folder) being written.
        path: PathBuf,
        /// The error.
        #[source]
        source: io::Error,
    },
}

/// One output file, in memory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Artifact {
    /// File name inside the report folder (`sensor.png`, `index.html`, ...).
    pub file_name: String,
    /// Its contents.
    pub bytes: Vec<u8>,
}

/// File name of the animation.
pub const ANIMATION_FILE: &str = "animation.gif";
/// File name of the report page.
pub const PAGE_FILE: &str = "index.html";

/// Checks what every renderer relies on.
pub(crate) fn validate(ctx: &ReportContext, steps: &[StepRecord]) -> Result<(), ReportError> {
    if steps.is_empty() {
        return Err(ReportError::NoSteps);
    }
    if !(ctx.dt.is_finite() && ctx.dt > 0.0) {
        return Err(ReportError::InvalidContext(format!(
            "dt must be a positive number, got {}",
            ctx.dt
        )));
    }
    common::ensure_font()
}

/// Renders every figure of [`FIGURES`] that applies to the run (the path figure only for
/// a model with a planar pose), each as PNG and SVG: `sensor.png`, `sensor.svg`, ...
///
/// # Errors
///
/// [`ReportError::NoSteps`] for an empty run, [`ReportError::InvalidContext`] for a `dt`
/// that is not a positive number, [`ReportError::Draw`] or [`ReportError::Encode`] if drawing
/// or encoding fails.
pub fn render_figures(
    ctx: &ReportContext,
    steps: &[StepRecord],
) -> Result<Vec<Artifact>, ReportError> {
    validate(ctx, steps)?;
    let mut out = Vec::with_capacity(2 * FIGURES.len());
    for fig in FIGURES.iter().filter(|f| f.applies(ctx)) {
        out.push(Artifact {
            file_name: format!("{}.png", fig.name),
            bytes: fig.png(ctx, steps)?,
        });
        out.push(Artifact {
            file_name: format!("{}.svg", fig.name),
            bytes: fig.svg(ctx, steps)?.into_bytes(),
        });
    }
    Ok(out)
}

/// Renders every file of the report in memory: the figures ([`render_figures`]), then
/// `animation.gif` (for a model with a planar pose), then `index.html`. The animation is drawn on a second thread while
/// the figures are drawn on this one.
///
/// # Errors
///
/// [`ReportError::NoSteps`] for an empty run, [`ReportError::InvalidContext`] for a `dt`
/// that is not a positive number, [`ReportError::Draw`] or [`ReportError::Encode`] if drawing
/// or encoding fails.
pub fn render_report(
    ctx: &ReportContext,
    steps: &[StepRecord],
    summary: &RunSummary,
) -> Result<Vec<Artifact>, ReportError> {
    if steps.is_empty() {
        // Zero steps (the start within the goal tolerance) is a success: say so.
        return empty::render(ctx, summary);
    }
    validate(ctx, steps)?;
    let (figures, gif) = std::thread::scope(|s| {
        let anim = s.spawn(|| {
            if ctx.pose.is_some() {
                animation::render_gif(ctx, steps).map(Some)
            } else {
                Ok(None)
            }
        });
        let figures = render_figures(ctx, steps);
        let gif = anim.join().unwrap_or_else(|_| {
            Err(ReportError::Draw {
                figure: "animation".to_string(),
                message: "the drawing thread panicked".to_string(),
            })
        });
        (figures, gif)
    });
    let mut out = figures?;
    if let Some(gif) = gif? {
        out.push(Artifact {
            file_name: ANIMATION_FILE.to_string(),
            bytes: gif,
        });
    }
    let page = html::render_page(ctx, summary, &out);
    out.push(Artifact {
        file_name: PAGE_FILE.to_string(),
        bytes: page.into_bytes(),
    });
    Ok(out)
}

/// Writes the whole report into `dir` (created if missing) and returns the paths written,
/// in the order of [`render_report`].
///
/// Nothing is written before everything has rendered. Each file is then written as
/// `.NAME.partial` and renamed to `NAME`, `index.html` last; on an error the partial files
/// are removed.
///
/// # Errors
///
/// Those of [`render_report`], and [`ReportError::Io`] if the folder or a file cannot
/// be written.
pub fn write_report(
    dir: &Path,
    ctx: &ReportContext,
    steps: &[StepRecord],
    summary: &RunSummary,
) -> Result<Vec<PathBuf>, ReportError> {
    let artifacts = render_report(ctx, steps, summary)?;
    write_artifacts(dir, &artifacts)
}

/// Writes `artifacts` into `dir` through temporary names (see [`write_report`]).
pub fn write_artifacts(dir: &Path, artifacts: &[Artifact]) -> Result<Vec<PathBuf>, ReportError> {
    let files: Vec<(&str, &[u8])> = artifacts
        .iter()
        .map(|a| (a.file_name.as_str(), a.bytes.as_slice()))
        .collect();
    crate::atomic::write_files(dir, &files).map_err(|e| match e {
        crate::atomic::OutputError::Io { path, source } => ReportError::Io { path, source },
        other => ReportError::Io {
            path: dir.to_path_buf(),
            source: io::Error::other(other.to_string()),
        },
    })
}

/// The first step at which the estimator ran, if it ever did.
pub fn estimator_start(steps: &[StepRecord]) -> Option<usize> {
    steps.iter().position(|s| s.estimator.is_some())
}
