//! Monte Carlo: one scenario run over many seeds in parallel, with statistics.
//!
//! [`run`] runs the closed loop ([`recede::scenario::run`], default solver settings) once per seed
//! of a range on a rayon thread pool of `jobs` threads; each seed's noise is
//! [`Scenario::noise_source`]`(seed)`. A run that fails (an error, or even a panic) becomes a
//! row with its error text; the others go on. Rows are kept in seed order and every
//! statistic is computed sequentially from them, so the [`MonteCarloResult::outcomes`] and the
//! [`Summary`] are the same, bit for bit, whatever `jobs` is. Wall-clock numbers (solve times)
//! are kept apart, in [`RunTiming`] and [`TimingSummary`].
//!
//! [`write()`] writes `runs.csv` (one row per seed), `distributions.png` / `.svg` (histograms
//! of the per-run results) and `summary.json` into a folder, each through a temporary name,
//! `summary.json` last; [`format_table`] is the terminal table. [`compare`] runs the same
//! seeds with the MHE and with the EKF; [`write_comparison`] and [`format_comparison`] show
//! both side by side with a paired, seed-by-seed count of which estimator did better.
//!
//! ```no_run
//! use recede::scenario::Scenario;
//! use recede_cli::montecarlo;
//!
//! let scenario = Scenario::builtin("seed").unwrap();
//! let result = montecarlo::run(&scenario, 0..100, 2, |_done| {}).unwrap();
//! print!("{}", montecarlo::format_table(&result));
//! montecarlo::write(std::path::Path::new("runs/mc"), &result).unwrap();
//! ```

use std::fmt::Write as _;
use std::ops::Range;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;
use recede::scenario::{EstimatorKind, Scenario, ScenarioError};
use recede::sim::record::{Percentiles, RunSummary, StepRecord};
use recede::sim::{LoopSettings, RunOutput};
use serde::Serialize;

use crate::report::{palette, write_artifacts, Artifact, ReportError};

mod figure;
mod files;
mod runner;
mod stats;
mod table;

pub use figure::{render_figure, FIGURE_SIZE};
pub use files::{runs_csv, summary_json, write, write_comparison, CSV_HEADER};
pub use runner::{compare, run, Comparison, Paired};
use stats::{quantile, TimeHistogram};
pub use stats::{Stats, TimePercentiles};
use table::estimator_label;
pub use table::{format_comparison, format_table};

/// File name of the per-seed table.
pub const RUNS_FILE: &str = "runs.csv";
/// File name of the summary.
pub const SUMMARY_FILE: &str = "summary.json";
/// File stem of the distributions figure (`.png` and `.svg`).
pub const FIGURE_NAME: &str = "distributions";
/// The most runs one Monte Carlo takes (each keeps a row of about 300 bytes).
pub const MAX_RUNS: u64 = 1_000_000;
/// File name of the comparison summary written by [`write_comparison`].
pub const COMPARISON_FILE: &str = "comparison.json";

/// Why a Monte Carlo could not be run or written.
#[derive(Debug, thiserror::Error)]
pub enum MonteCarloError {
    /// The scenario is not valid.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// The seed range is empty.
    #[error("the number of runs must be at least 1")]
    NoRuns,
    /// More runs than [`MAX_RUNS`].
    #[error("at most {MAX_RUNS} runs at a time, got {runs}")]
    TooManyRuns {
        /// Runs asked for.
        runs: u64,
    },
    /// The thread pool could not be built.
    #[error("could not start {jobs} worker threads: {message}")]
    ThreadPool {
        /// Threads asked for.
        jobs: usize,
        /// What rayon said.
        message: String,
    },
    /// Serialising the summary failed.
    #[error("summary.json: {0}")]
    Json(#[from] serde_json::Error),
    /// Drawing or writing the files failed.
    #[error("{0}")]
    Report(#[from] ReportError),
}

/// What one seed's run gave: everything here is reproducible (no wall-clock time).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunOutcome {
    /// The seed of the noise.
    pub seed: u64,
    /// Whether the estimate came within the goal tolerance before the time limit.
    pub reached_goal: bool,
    /// Steps taken.
    pub steps: usize,
    /// Time at which the run stopped, s.
    pub final_time: f64,
    /// Distance from the final estimate to the goal (the stop criterion).
    pub final_estimate_distance: f64,
    /// Distance from the final ground truth to the goal.
    pub final_truth_distance: f64,
    /// Distance from the final estimate to the final ground truth (heading wrapped).
    pub final_estimation_error: f64,
    /// Root-mean-square estimation error of `[px, py, theta]` over the estimator's steps.
    pub rmse: [f64; 3],
    /// MPC iterations per solve: median, p90, max.
    pub mpc_iterations: Percentiles,
    /// Estimator iterations per solve (0 for the EKF): median, p90, max.
    pub estimator_iterations: Percentiles,
    /// Steps where the MPC fell back to its previous plan.
    pub mpc_fallbacks: usize,
    /// Steps where the estimator fell back to the model prediction.
    pub estimator_fallbacks: usize,
    /// How many NaN or infinite numbers the run's records and summary hold (0 expected).
    pub non_finite: usize,
    /// Why the run failed, when it did (`panic: ...` for a panic); the other fields are
    /// then zero.
    pub error: Option<String>,
}

/// The wall-clock side of one seed's run (differs from run to run).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RunTiming {
    /// MPC solve times, s.
    pub mpc_time: Percentiles,
    /// Estimator solve times, s.
    pub estimator_time: Percentiles,
    /// The whole closed loop, s.
    pub wall_time_s: f64,
}

/// One seed: its outcome and its timing.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedRun {
    /// The reproducible part.
    pub outcome: RunOutcome,
    /// The wall-clock part.
    pub timing: RunTiming,
}

/// The statistics of a Monte Carlo: everything reproducible, the same whatever `jobs` is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The scenario's name.
    pub scenario: String,
    /// The estimator (`mhe` or `ekf`).
    pub estimator: String,
    /// The first seed.
    pub first_seed: u64,
    /// Runs (seeds `first_seed .. first_seed + runs`).
    pub runs: usize,
    /// Runs whose estimate reached the goal.
    pub reached_goal: usize,
    /// `reached_goal / runs`.
    pub success_rate: f64,
    /// Runs that failed with an error or a panic (counted in `runs`, not in the statistics).
    pub errors: usize,
    /// Runs that panicked (also counted in `errors`).
    pub panics: usize,
    /// Runs that finished without an error (reached the goal or not): the runs every
    /// statistic below covers.
    pub finished: usize,
    /// Why runs failed: each distinct reason with the number of runs, most frequent first.
    pub failures: Vec<FailureCount>,
    /// Runs with any NaN or infinite number in their records.
    pub non_finite_runs: usize,
    /// Distance from the final ground truth to the goal, m (the controller and the
    /// estimator together).
    pub final_truth_distance: Stats,
    /// Distance from the final estimate to the goal.
    pub final_estimate_distance: Stats,
    /// Distance from the final estimate to the final ground truth.
    pub final_estimation_error: Stats,
    /// RMSE of `[px, py, theta]` over each run.
    pub rmse: [Stats; 3],
    /// Steps per run.
    pub steps: Stats,
    /// MPC iterations per solve: the per-run medians.
    pub mpc_iterations_median: Stats,
    /// Estimator iterations per solve: the per-run medians.
    pub estimator_iterations_median: Stats,
    /// MPC fallbacks, all runs together.
    pub mpc_fallbacks: usize,
    /// Estimator fallbacks, all runs together.
    pub estimator_fallbacks: usize,
    /// Runs with at least one MPC fallback.
    pub runs_with_mpc_fallback: usize,
    /// Runs with at least one estimator fallback.
    pub runs_with_estimator_fallback: usize,
}

/// One reason runs failed for, and how many runs failed for it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FailureCount {
    /// The error text (`panic: ...` for a panic).
    pub reason: String,
    /// Runs that failed with it.
    pub runs: usize,
}

/// The wall-clock side of a Monte Carlo.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct TimingSummary {
    /// Worker threads.
    pub jobs: usize,
    /// Wall-clock time of the whole Monte Carlo, s.
    pub wall_time_s: f64,
    /// Every MPC solve of every run.
    pub mpc_time: TimePercentiles,
    /// Every estimator solve of every run.
    pub estimator_time: TimePercentiles,
}

/// A finished Monte Carlo.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloResult {
    /// The scenario that ran (with the estimator it ran with).
    pub scenario: Scenario,
    /// The seeds.
    pub seeds: Range<u64>,
    /// One entry per seed, in seed order.
    pub runs: Vec<SeedRun>,
    /// The statistics (reproducible).
    pub summary: Summary,
    /// The timings (not reproducible).
    pub timing: TimingSummary,
}

impl MonteCarloResult {
    /// The reproducible per-seed outcomes, in seed order: what must not depend on `jobs`.
    pub fn outcomes(&self) -> Vec<&RunOutcome> {
        self.runs.iter().map(|r| &r.outcome).collect()
    }
}

/// The estimator named `name`: `mhe` or `ekf` (for a `--estimator` option).
pub fn parse_estimator(name: &str) -> Result<EstimatorKind, String> {
    match name.trim().to_ascii_lowercase().as_str() {
        "mhe" => Ok(EstimatorKind::Mhe),
        "ekf" => Ok(EstimatorKind::Ekf),
        other => Err(format!(
            "unknown estimator {other:?}: expected \"mhe\" or \"ekf\""
        )),
    }
}

/// The name of an estimator, as [`parse_estimator`] reads it.
pub fn estimator_name(kind: EstimatorKind) -> &'static str {
    match kind {
        EstimatorKind::Mhe => "mhe",
        EstimatorKind::Ekf => "ekf",
    }
}

/// `scenario` with its estimator replaced by `kind` (everything else unchanged).
pub fn with_estimator(scenario: &Scenario, kind: EstimatorKind) -> Scenario {
    let mut s = scenario.clone();
    s.estimator.kind = kind;
    s
}

/// The seeds `first .. first + runs` (saturating at `u64::MAX`: see [`checked_seeds`] for
/// a range that is never cut short).
pub fn seeds(first: u64, runs: u64) -> Range<u64> {
    first..first.saturating_add(runs)
}

/// The seeds `first .. first + runs`, or `None` when the range would go past `u64::MAX`
/// (so that it would hold fewer than `runs` seeds).
pub fn checked_seeds(first: u64, runs: u64) -> Option<Range<u64>> {
    first.checked_add(runs).map(|end| first..end)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimator_names_round_trip() {
        for kind in [EstimatorKind::Mhe, EstimatorKind::Ekf] {
            assert_eq!(parse_estimator(estimator_name(kind)), Ok(kind));
        }
        assert_eq!(parse_estimator(" EKF "), Ok(EstimatorKind::Ekf));
        assert!(parse_estimator("ukf").unwrap_err().contains("\"ukf\""));
    }
}
