//! Figures, an animation and a self-contained HTML page for one closed-loop run.
//!
//! Everything here reads only a [`ReportContext`] (what the scenario says), the run's
//! [`StepRecord`]s and its [`RunSummary`]:
//!
//! | file | what it shows | module |
//! |---|---|---|
//! | `sensor.png`, `sensor.svg` | range and bearing over time, ground truth vs noisy measurement | [`sensor`] |
//! | `states.png`, `states.svg` | `px`, `py`, `theta` over time: truth, estimate, position from the measurement alone, the MHE start | [`states`] |
//! | `path.png`, `path.svg` | the plane: paths, start, goal, sensor, obstacles, tracking reference | [`path`] |
//! | `controls.png`, `controls.svg` | commanded and applied `v`, `omega`, with their bounds | [`controls`] |
//! | `solve_times.png`, `solve_times.svg` | MPC and MHE solve time (log scale) and iterations per step | [`solve_times`] |
//! | `animation.gif` | the robot, its path so far and the MPC's predicted horizon, step by step | [`animation`] |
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
pub(crate) mod common;
pub mod controls;
pub mod empty;
pub(crate) mod encode;
pub mod html;
pub mod path;
pub mod sensor;
pub mod solve_times;
pub mod states;

pub use common::palette;

/// A round obstacle in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre x, m.
    pub x: f64,
    /// Centre y, m.
    pub y: f64,
    /// Diameter, m.
    pub diameter: f64,
}

/// What the report needs to know about the scenario, beyond the run's records.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportContext {
    /// The scenario's name (titles and the page heading).
    pub scenario_name: String,
    /// Sample time, s (time axes and the animation's frame delay).
    pub dt: f64,
    /// Goal state `[px, py, theta]` (for tracking: the end of the reference).
    pub goal: [f64; 3],
    /// Robot diameter, m (the animation's body; 0 draws a default-sized marker).
    pub robot_diameter: f64,
    /// Round obstacles (empty when the scenario has none).
    pub obstacles: Vec<Obstacle>,
    /// The tracking reference `[x, y]` points to draw in the plane (empty unless tracking).
    pub reference_path: Vec<[f64; 2]>,
    /// Control lower bounds `[v, omega]`.
    pub control_lower: [f64; 2],
    /// Control upper bounds `[v, omega]`.
    pub control_upper: [f64; 2],
    /// The scenario TOML that produced the run, shown verbatim on the page.
    pub scenario_toml: String,
    /// Extra rows for the page's summary table, shown before the rows the page derives from
    /// the [`RunSummary`] itself (e.g. seed, integrator, horizons, wall-clock time).
    pub summary_rows: Vec<(String, String)>,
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

/// The figures' file stems, in the order the page shows them.
pub const FIGURES: [&str; 5] = [
    sensor::NAME,
    states::NAME,
    path::NAME,
    controls::NAME,
    solve_times::NAME,
];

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

/// Renders the five figures, each as PNG and SVG: `sensor.png`, `sensor.svg`, `states.png`,
/// ... in [`FIGURES`] order.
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
    let mut out = Vec::with_capacity(10);
    let mut push = |name: &str, png: Vec<u8>, svg: String| {
        out.push(Artifact {
            file_name: format!("{name}.png"),
            bytes: png,
        });
        out.push(Artifact {
            file_name: format!("{name}.svg"),
            bytes: svg.into_bytes(),
        });
    };
    push(
        sensor::NAME,
        sensor::render_png(ctx, steps)?,
        sensor::render_svg(ctx, steps)?,
    );
    push(
        states::NAME,
        states::render_png(ctx, steps)?,
        states::render_svg(ctx, steps)?,
    );
    push(
        path::NAME,
        path::render_png(ctx, steps)?,
        path::render_svg(ctx, steps)?,
    );
    push(
        controls::NAME,
        controls::render_png(ctx, steps)?,
        controls::render_svg(ctx, steps)?,
    );
    push(
        solve_times::NAME,
        solve_times::render_png(ctx, steps)?,
        solve_times::render_svg(ctx, steps)?,
    );
    Ok(out)
}

/// Renders every file of the report in memory: the figures ([`render_figures`]), then
/// `animation.gif`, then `index.html`. The animation is drawn on a second thread while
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
        let anim = s.spawn(|| animation::render_gif(ctx, steps));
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
    out.push(Artifact {
        file_name: ANIMATION_FILE.to_string(),
        bytes: gif?,
    });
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

/// The first step at which the estimator ran (the MHE start), if it ever did.
pub fn estimator_start(steps: &[StepRecord]) -> Option<usize> {
    steps.iter().position(|s| s.estimator.is_some())
}
