//! Monte Carlo: one scenario run over many seeds in parallel, with statistics.
//!
//! [`run`] runs the closed loop ([`recede::sim::run`], default solver settings) once per seed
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

/// Mean, median, 95th percentile and maximum of the finite values of a per-run quantity.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Stats {
    /// How many finite values the statistics cover.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

impl Stats {
    /// The statistics of the finite values of `values` (all zero when there are none).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Self::default();
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        Self {
            count: n,
            mean: v.iter().sum::<f64>() / n as f64,
            median: quantile(&v, 0.5),
            p95: quantile(&v, 0.95),
            max: v[n - 1],
        }
    }
}

/// The `q` quantile of sorted `v` (nearest rank, as [`Percentiles::of`]).
fn quantile(v: &[f64], q: f64) -> f64 {
    v[((v.len() - 1) as f64 * q).round() as usize]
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

/// Percentiles of solve times over all solves of all runs, s. The mean and the maximum are
/// exact; the percentiles come from logarithmic bins and are within 1.2 % of the exact ones.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct TimePercentiles {
    /// Number of solves.
    pub solves: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

/// Solve times collected over many runs in bounded memory: logarithmic bins of 1.2 %
/// relative width from 1 ns to 1000 s, plus the exact count, sum and maximum.
#[derive(Debug, Clone)]
struct TimeHistogram {
    counts: Vec<u64>,
    solves: usize,
    sum: f64,
    max: f64,
}

/// The lower edge of the first bin, s; anything shorter falls into bin 0.
const HIST_LOW: f64 = 1e-9;
/// Bins per decade (a bin spans a factor 10^(1/200), 1.16 %).
const HIST_PER_DECADE: f64 = 200.0;
/// Decades covered above [`HIST_LOW`]; anything longer falls into the last bin.
const HIST_DECADES: usize = 12;

impl TimeHistogram {
    fn new() -> Self {
        Self {
            counts: vec![0; HIST_DECADES * HIST_PER_DECADE as usize + 1],
            solves: 0,
            sum: 0.0,
            max: 0.0,
        }
    }

    fn add(&mut self, times: &[f64]) {
        let last = self.counts.len() - 1;
        for &t in times {
            if !t.is_finite() || t < 0.0 {
                continue;
            }
            self.solves += 1;
            self.sum += t;
            self.max = self.max.max(t);
            let bin = if t <= HIST_LOW {
                0
            } else {
                ((t / HIST_LOW).log10() * HIST_PER_DECADE).floor() as usize + 1
            };
            self.counts[bin.min(last)] += 1;
        }
    }

    /// The `q` quantile (nearest rank), as the geometric middle of its bin, at most the
    /// maximum.
    fn quantile(&self, q: f64) -> f64 {
        let rank = ((self.solves - 1) as f64 * q).round() as u64;
        let mut seen = 0u64;
        for (bin, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen > rank {
                let value = if bin == 0 {
                    HIST_LOW
                } else {
                    HIST_LOW * 10f64.powf((bin as f64 - 0.5) / HIST_PER_DECADE)
                };
                return value.min(self.max);
            }
        }
        self.max
    }

    fn percentiles(&self) -> TimePercentiles {
        if self.solves == 0 {
            return TimePercentiles::default();
        }
        TimePercentiles {
            solves: self.solves,
            mean: self.sum / self.solves as f64,
            p50: self.quantile(0.5),
            p90: self.quantile(0.9),
            p99: self.quantile(0.99),
            max: self.max,
        }
    }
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

/// The seeds `first .. first + runs` (saturating at `u64::MAX`).
pub fn seeds(first: u64, runs: u64) -> Range<u64> {
    first..first.saturating_add(runs)
}

/// What one worker returns for a seed: the row, and every solve time (for the totals).
struct SeedResult {
    run: SeedRun,
    mpc_times: Vec<f64>,
    estimator_times: Vec<f64>,
}

fn count_non_finite(values: &[f64]) -> usize {
    values.iter().filter(|v| !v.is_finite()).count()
}

fn step_non_finite(s: &StepRecord) -> usize {
    let mut n = count_non_finite(&[s.t, s.mpc.time_s])
        + count_non_finite(&s.truth)
        + count_non_finite(&s.estimate)
        + count_non_finite(&s.reference)
        + count_non_finite(&s.measurement_clean)
        + count_non_finite(&s.measurement)
        + count_non_finite(&s.control_commanded)
        + count_non_finite(&s.control_applied);
    if let Some(e) = &s.estimator {
        n += count_non_finite(&[e.time_s]);
    }
    n + s
        .predicted
        .iter()
        .map(|x| count_non_finite(x))
        .sum::<usize>()
}

fn summary_non_finite(s: &RunSummary) -> usize {
    let p = |p: &Percentiles| count_non_finite(&[p.median, p.p90, p.max]);
    count_non_finite(&[
        s.final_time,
        s.final_estimate_distance,
        s.final_truth_distance,
    ]) + count_non_finite(&s.rmse)
        + p(&s.mpc_time)
        + p(&s.estimator_time)
        + p(&s.mpc_iterations)
        + p(&s.estimator_iterations)
}

fn failed(seed: u64, error: String) -> SeedResult {
    SeedResult {
        run: SeedRun {
            outcome: RunOutcome {
                seed,
                reached_goal: false,
                steps: 0,
                final_time: 0.0,
                final_estimate_distance: 0.0,
                final_truth_distance: 0.0,
                final_estimation_error: 0.0,
                rmse: [0.0; 3],
                mpc_iterations: Percentiles::default(),
                estimator_iterations: Percentiles::default(),
                mpc_fallbacks: 0,
                estimator_fallbacks: 0,
                non_finite: 0,
                error: Some(error),
            },
            timing: RunTiming::default(),
        },
        mpc_times: Vec::new(),
        estimator_times: Vec::new(),
    }
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".to_string()
    }
}

/// Runs `scenario` once with the noise of `seed` and condenses the output.
fn run_seed(scenario: &Scenario, seed: u64) -> SeedResult {
    let started = Instant::now();
    let output = catch_unwind(AssertUnwindSafe(|| -> Result<RunOutput, String> {
        let mut noise = scenario.noise_source(seed).map_err(|e| e.to_string())?;
        recede::scenario::run(scenario, &mut noise, &LoopSettings::default())
            .map_err(|e| e.to_string())
    }));
    let wall_time_s = started.elapsed().as_secs_f64();
    let out = match output {
        Ok(Ok(out)) => out,
        Ok(Err(e)) => return failed(seed, e),
        Err(payload) => return failed(seed, format!("panic: {}", panic_text(payload.as_ref()))),
    };
    let s = &out.summary;
    let non_finite = out.steps.iter().map(step_non_finite).sum::<usize>()
        + summary_non_finite(s)
        + count_non_finite(&out.final_truth)
        + count_non_finite(&out.final_estimate);
    let mpc_times: Vec<f64> = out.steps.iter().map(|st| st.mpc.time_s).collect();
    // The last estimator solve is in no step record (no step followed it): the run's
    // percentiles cover it, the totals over all solves leave it out.
    let estimator_times: Vec<f64> = out
        .steps
        .iter()
        .filter_map(|st| st.estimator.as_ref().map(|e| e.time_s))
        .collect();
    SeedResult {
        run: SeedRun {
            outcome: RunOutcome {
                seed,
                reached_goal: s.reached_goal,
                steps: s.steps,
                final_time: s.final_time,
                final_estimate_distance: s.final_estimate_distance,
                final_truth_distance: s.final_truth_distance,
                final_estimation_error: out.final_estimation_error(),
                rmse: std::array::from_fn(|i| s.rmse.get(i).copied().unwrap_or(0.0)),
                mpc_iterations: s.mpc_iterations,
                estimator_iterations: s.estimator_iterations,
                mpc_fallbacks: s.mpc_fallbacks,
                estimator_fallbacks: s.estimator_fallbacks,
                non_finite,
                error: None,
            },
            timing: RunTiming {
                mpc_time: s.mpc_time,
                estimator_time: s.estimator_time,
                wall_time_s,
            },
        },
        mpc_times,
        estimator_times,
    }
}

fn summarize(scenario: &Scenario, seeds: &Range<u64>, runs: &[SeedRun]) -> Summary {
    let ok: Vec<&RunOutcome> = runs
        .iter()
        .map(|r| &r.outcome)
        .filter(|o| o.error.is_none())
        .collect();
    let stats = |f: &dyn Fn(&RunOutcome) -> f64| Stats::of(ok.iter().map(|o| f(o)));
    let reached = ok.iter().filter(|o| o.reached_goal).count();
    let n = runs.len();
    Summary {
        scenario: scenario.name.clone(),
        estimator: estimator_name(scenario.estimator.kind).to_string(),
        first_seed: seeds.start,
        runs: n,
        reached_goal: reached,
        success_rate: if n > 0 {
            reached as f64 / n as f64
        } else {
            0.0
        },
        errors: n - ok.len(),
        panics: runs
            .iter()
            .filter(|r| {
                r.outcome
                    .error
                    .as_deref()
                    .is_some_and(|e| e.starts_with("panic:"))
            })
            .count(),
        non_finite_runs: ok.iter().filter(|o| o.non_finite > 0).count(),
        final_truth_distance: stats(&|o| o.final_truth_distance),
        final_estimate_distance: stats(&|o| o.final_estimate_distance),
        final_estimation_error: stats(&|o| o.final_estimation_error),
        rmse: [
            stats(&|o| o.rmse[0]),
            stats(&|o| o.rmse[1]),
            stats(&|o| o.rmse[2]),
        ],
        steps: stats(&|o| o.steps as f64),
        mpc_iterations_median: stats(&|o| o.mpc_iterations.median),
        estimator_iterations_median: stats(&|o| o.estimator_iterations.median),
        mpc_fallbacks: ok.iter().map(|o| o.mpc_fallbacks).sum(),
        estimator_fallbacks: ok.iter().map(|o| o.estimator_fallbacks).sum(),
        runs_with_mpc_fallback: ok.iter().filter(|o| o.mpc_fallbacks > 0).count(),
        runs_with_estimator_fallback: ok.iter().filter(|o| o.estimator_fallbacks > 0).count(),
    }
}

fn thread_pool(jobs: usize) -> Result<rayon::ThreadPool, MonteCarloError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("recede-mc-{i}"))
        .build()
        .map_err(|e| MonteCarloError::ThreadPool {
            jobs,
            message: e.to_string(),
        })
}

/// Runs `scenario` once per seed of `seeds` on `jobs` worker threads (0: one per core).
///
/// `progress(done)` is called from the workers after each run with the number of runs
/// finished so far (1, 2, ..., in completion order; it must be cheap). The scenario is
/// validated first; a run that fails is a row with its error, not an error of the whole.
pub fn run(
    scenario: &Scenario,
    seeds: Range<u64>,
    jobs: usize,
    progress: impl Fn(usize) + Sync,
) -> Result<MonteCarloResult, MonteCarloError> {
    check(scenario, &seeds)?;
    let pool = thread_pool(jobs)?;
    let started = Instant::now();
    let done = AtomicUsize::new(0);
    let results = run_on(&pool, scenario, &seeds, &done, &progress);
    Ok(assemble(
        scenario,
        seeds,
        results,
        pool.current_num_threads(),
        started,
    ))
}

/// Runs every seed on `pool`; the rows in seed order, and the solve-time histograms
/// (MPC, estimator).
fn run_on(
    pool: &rayon::ThreadPool,
    scenario: &Scenario,
    seeds: &Range<u64>,
    done: &AtomicUsize,
    progress: &(impl Fn(usize) + Sync),
) -> (Vec<SeedRun>, [TimeHistogram; 2]) {
    let histograms = Mutex::new([TimeHistogram::new(), TimeHistogram::new()]);
    let runs = pool.install(|| {
        let seeds: Vec<u64> = seeds.clone().collect();
        seeds
            .into_par_iter()
            // One seed per task: runs differ in length, so let idle workers steal.
            .with_max_len(1)
            .map(|seed| {
                let r = run_seed(scenario, seed);
                {
                    let mut h = histograms.lock().unwrap_or_else(|e| e.into_inner());
                    h[0].add(&r.mpc_times);
                    h[1].add(&r.estimator_times);
                }
                progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                r.run
            })
            .collect()
    });
    (
        runs,
        histograms.into_inner().unwrap_or_else(|e| e.into_inner()),
    )
}

fn assemble(
    scenario: &Scenario,
    seeds: Range<u64>,
    (runs, histograms): (Vec<SeedRun>, [TimeHistogram; 2]),
    jobs: usize,
    started: Instant,
) -> MonteCarloResult {
    let summary = summarize(scenario, &seeds, &runs);
    MonteCarloResult {
        scenario: scenario.clone(),
        seeds,
        runs,
        summary,
        timing: TimingSummary {
            jobs,
            wall_time_s: started.elapsed().as_secs_f64(),
            mpc_time: histograms[0].percentiles(),
            estimator_time: histograms[1].percentiles(),
        },
    }
}

/// Checks what [`run`] and [`compare`] need before anything runs.
fn check(scenario: &Scenario, seeds: &Range<u64>) -> Result<(), MonteCarloError> {
    scenario.validate()?;
    if seeds.is_empty() {
        return Err(MonteCarloError::NoRuns);
    }
    let runs = seeds.end - seeds.start;
    if runs > MAX_RUNS {
        return Err(MonteCarloError::TooManyRuns { runs });
    }
    Ok(())
}

/// The same seeds with the MHE and with the EKF.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The MHE's Monte Carlo.
    pub mhe: MonteCarloResult,
    /// The EKF's Monte Carlo.
    pub ekf: MonteCarloResult,
    /// Seed-by-seed: which estimator did better.
    pub paired: Paired,
}

/// Seed-by-seed counts over the seeds where both runs finished without error: on how many
/// the MHE was strictly better (smaller) than the EKF, and the other way round.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Paired {
    /// Seeds where both runs finished.
    pub seeds: usize,
    /// Final ground-truth distance to the goal: `[MHE smaller, EKF smaller]`.
    pub final_truth_distance: [usize; 2],
    /// Final estimation error: `[MHE smaller, EKF smaller]`.
    pub final_estimation_error: [usize; 2],
    /// Position RMSE `hypot(rmse_px, rmse_py)`: `[MHE smaller, EKF smaller]`.
    pub position_rmse: [usize; 2],
    /// Heading RMSE: `[MHE smaller, EKF smaller]`.
    pub heading_rmse: [usize; 2],
    /// Reached the goal: `[MHE only, EKF only]`.
    pub reached_goal: [usize; 2],
}

fn paired(mhe: &MonteCarloResult, ekf: &MonteCarloResult) -> Paired {
    let mut p = Paired::default();
    let count = |a: f64, b: f64, slot: &mut [usize; 2]| {
        if a < b {
            slot[0] += 1;
        } else if b < a {
            slot[1] += 1;
        }
    };
    for (m, e) in mhe.runs.iter().zip(&ekf.runs) {
        let (m, e) = (&m.outcome, &e.outcome);
        if m.error.is_some() || e.error.is_some() {
            continue;
        }
        p.seeds += 1;
        count(
            m.final_truth_distance,
            e.final_truth_distance,
            &mut p.final_truth_distance,
        );
        count(
            m.final_estimation_error,
            e.final_estimation_error,
            &mut p.final_estimation_error,
        );
        count(
            m.rmse[0].hypot(m.rmse[1]),
            e.rmse[0].hypot(e.rmse[1]),
            &mut p.position_rmse,
        );
        count(m.rmse[2], e.rmse[2], &mut p.heading_rmse);
        match (m.reached_goal, e.reached_goal) {
            (true, false) => p.reached_goal[0] += 1,
            (false, true) => p.reached_goal[1] += 1,
            _ => {}
        }
    }
    p
}

/// Runs the seeds of `seeds` with `scenario`'s MHE and with the EKF (the scenario's
/// estimator kind is overridden for each), on one pool of `jobs` threads. `progress(done)`
/// counts runs of both, up to `2 * seeds.len()`.
pub fn compare(
    scenario: &Scenario,
    seeds: Range<u64>,
    jobs: usize,
    progress: impl Fn(usize) + Sync,
) -> Result<Comparison, MonteCarloError> {
    let mhe_scenario = with_estimator(scenario, EstimatorKind::Mhe);
    let ekf_scenario = with_estimator(scenario, EstimatorKind::Ekf);
    check(&mhe_scenario, &seeds)?;
    let pool = thread_pool(jobs)?;
    let jobs = pool.current_num_threads();
    let done = AtomicUsize::new(0);
    let started = Instant::now();
    let results = run_on(&pool, &mhe_scenario, &seeds, &done, &progress);
    let mhe = assemble(&mhe_scenario, seeds.clone(), results, jobs, started);
    let started = Instant::now();
    let results = run_on(&pool, &ekf_scenario, &seeds, &done, &progress);
    let ekf = assemble(&ekf_scenario, seeds, results, jobs, started);
    let paired = paired(&mhe, &ekf);
    Ok(Comparison { mhe, ekf, paired })
}

// ---------------------------------------------------------------------------------------
// Files.

/// The header of `runs.csv`: the reproducible columns, then the wall-clock ones, then the
/// error text.
pub const CSV_HEADER: &str = "seed,reached_goal,steps,final_time,final_estimate_distance,\
final_truth_distance,final_estimation_error,rmse_px,rmse_py,rmse_theta,\
mpc_iterations_median,mpc_iterations_p90,mpc_iterations_max,\
estimator_iterations_median,estimator_iterations_p90,estimator_iterations_max,\
mpc_fallbacks,estimator_fallbacks,non_finite,\
mpc_time_median_s,mpc_time_p90_s,mpc_time_max_s,\
estimator_time_median_s,estimator_time_p90_s,estimator_time_max_s,wall_time_s,error";

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// `runs.csv` as text: [`CSV_HEADER`], then one row per seed in seed order. Numbers use
/// Rust's shortest round-trip formatting.
pub fn runs_csv(result: &MonteCarloResult) -> String {
    let mut out = String::with_capacity(64 + result.runs.len() * 320);
    out.push_str(CSV_HEADER);
    out.push('\n');
    for r in &result.runs {
        let (o, t) = (&r.outcome, &r.timing);
        let p = |p: &Percentiles| format!("{},{},{}", p.median, p.p90, p.max);
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            o.seed,
            o.reached_goal,
            o.steps,
            o.final_time,
            o.final_estimate_distance,
            o.final_truth_distance,
            o.final_estimation_error,
            o.rmse[0],
            o.rmse[1],
            o.rmse[2],
            p(&o.mpc_iterations),
            p(&o.estimator_iterations),
            o.mpc_fallbacks,
            o.estimator_fallbacks,
            o.non_finite,
            p(&t.mpc_time),
            p(&t.estimator_time),
            t.wall_time_s,
            csv_field(o.error.as_deref().unwrap_or("")),
        );
    }
    out
}

#[derive(Serialize)]
struct SummaryFile<'a> {
    #[serde(flatten)]
    summary: &'a Summary,
    timing: &'a TimingSummary,
}

/// `summary.json` as text: the [`Summary`] fields, and the [`TimingSummary`] under `timing`.
pub fn summary_json(result: &MonteCarloResult) -> Result<String, MonteCarloError> {
    let mut text = serde_json::to_string_pretty(&SummaryFile {
        summary: &result.summary,
        timing: &result.timing,
    })?;
    text.push('\n');
    Ok(text)
}

/// Writes `runs.csv`, `distributions.png`, `distributions.svg` and `summary.json` into
/// `dir` (created if missing) and returns the paths written.
///
/// Everything is rendered in memory first; each file is then written under a temporary
/// name and renamed, `summary.json` last, so a failure leaves no complete-looking output.
pub fn write(dir: &Path, result: &MonteCarloResult) -> Result<Vec<PathBuf>, MonteCarloError> {
    let (png, svg) = render_figure(&[result])?;
    let artifacts = [
        Artifact {
            file_name: RUNS_FILE.to_string(),
            bytes: runs_csv(result).into_bytes(),
        },
        Artifact {
            file_name: format!("{FIGURE_NAME}.png"),
            bytes: png,
        },
        Artifact {
            file_name: format!("{FIGURE_NAME}.svg"),
            bytes: svg.into_bytes(),
        },
        Artifact {
            file_name: SUMMARY_FILE.to_string(),
            bytes: summary_json(result)?.into_bytes(),
        },
    ];
    Ok(write_artifacts(dir, &artifacts)?)
}

#[derive(Serialize)]
struct ComparisonFile<'a> {
    scenario: &'a str,
    first_seed: u64,
    runs: usize,
    mhe: &'a Summary,
    ekf: &'a Summary,
    paired: &'a Paired,
    mhe_timing: &'a TimingSummary,
    ekf_timing: &'a TimingSummary,
}

/// Writes a comparison: each estimator's files ([`write()`]) into `dir/mhe` and `dir/ekf`,
/// then `dir/distributions.png` / `.svg` with both overlaid and `dir/comparison.json`
/// (both summaries and the [`Paired`] counts), last.
pub fn write_comparison(dir: &Path, cmp: &Comparison) -> Result<Vec<PathBuf>, MonteCarloError> {
    let (png, svg) = render_figure(&[&cmp.mhe, &cmp.ekf])?;
    let mut json = serde_json::to_string_pretty(&ComparisonFile {
        scenario: &cmp.mhe.summary.scenario,
        first_seed: cmp.mhe.summary.first_seed,
        runs: cmp.mhe.summary.runs,
        mhe: &cmp.mhe.summary,
        ekf: &cmp.ekf.summary,
        paired: &cmp.paired,
        mhe_timing: &cmp.mhe.timing,
        ekf_timing: &cmp.ekf.timing,
    })?;
    json.push('\n');
    let mut written = write(&dir.join("mhe"), &cmp.mhe)?;
    written.extend(write(&dir.join("ekf"), &cmp.ekf)?);
    written.extend(write_artifacts(
        dir,
        &[
            Artifact {
                file_name: format!("{FIGURE_NAME}.png"),
                bytes: png,
            },
            Artifact {
                file_name: format!("{FIGURE_NAME}.svg"),
                bytes: svg.into_bytes(),
            },
            Artifact {
                file_name: COMPARISON_FILE.to_string(),
                bytes: json.into_bytes(),
            },
        ],
    )?);
    Ok(written)
}

// ---------------------------------------------------------------------------------------
// The terminal table.

/// A length in metres or radians, in a readable unit-free format.
fn num(v: f64) -> String {
    if v == 0.0 {
        "0".to_string()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

/// Seconds as microseconds or milliseconds.
fn time(s: f64) -> String {
    if s < 1e-3 {
        format!("{:.1} µs", s * 1e6)
    } else {
        format!("{:.2} ms", s * 1e3)
    }
}

fn stats_row(out: &mut String, label: &str, s: &Stats) {
    let _ = writeln!(
        out,
        "  {label:<28} {:>10} {:>10} {:>10} {:>10}",
        num(s.mean),
        num(s.median),
        num(s.p95),
        num(s.max)
    );
}

fn time_row(out: &mut String, label: &str, t: &TimePercentiles) {
    let _ = writeln!(
        out,
        "  {label:<14} {:>8} solves  p50 {:>10}  p90 {:>10}  p99 {:>10}  max {:>10}",
        t.solves,
        time(t.p50),
        time(t.p90),
        time(t.p99),
        time(t.max)
    );
}

/// The statistics table printed after a Monte Carlo.
pub fn format_table(result: &MonteCarloResult) -> String {
    let s = &result.summary;
    let t = &result.timing;
    let mut out = String::new();
    let last = s.first_seed + s.runs as u64 - 1;
    let _ = writeln!(
        out,
        "Monte Carlo: scenario {}, estimator {}, seeds {}..={} ({} runs, {} jobs, {:.2} s)",
        s.scenario, s.estimator, s.first_seed, last, s.runs, t.jobs, t.wall_time_s
    );
    let _ = writeln!(
        out,
        "  reached the goal: {} of {} ({:.1} %)",
        s.reached_goal,
        s.runs,
        100.0 * s.success_rate
    );
    if s.errors > 0 || s.non_finite_runs > 0 {
        let _ = writeln!(
            out,
            "  failed runs: {} ({} panics); runs with non-finite numbers: {}",
            s.errors, s.panics, s.non_finite_runs
        );
    }
    let _ = writeln!(
        out,
        "  {:<28} {:>10} {:>10} {:>10} {:>10}",
        "per run", "mean", "median", "p95", "max"
    );
    stats_row(
        &mut out,
        "final truth-goal distance",
        &s.final_truth_distance,
    );
    stats_row(
        &mut out,
        "final estimate-goal dist.",
        &s.final_estimate_distance,
    );
    stats_row(
        &mut out,
        "final estimation error",
        &s.final_estimation_error,
    );
    stats_row(&mut out, "RMSE px (m)", &s.rmse[0]);
    stats_row(&mut out, "RMSE py (m)", &s.rmse[1]);
    stats_row(&mut out, "RMSE theta (rad)", &s.rmse[2]);
    stats_row(&mut out, "steps", &s.steps);
    let _ = writeln!(out, "  solve times over all solves:");
    time_row(&mut out, "MPC", &t.mpc_time);
    time_row(&mut out, estimator_label(&s.estimator), &t.estimator_time);
    let _ = writeln!(
        out,
        "  fallbacks: MPC {} (in {} runs), estimator {} (in {} runs)",
        s.mpc_fallbacks,
        s.runs_with_mpc_fallback,
        s.estimator_fallbacks,
        s.runs_with_estimator_fallback
    );
    out
}

fn estimator_label(name: &str) -> &'static str {
    if name == "ekf" {
        "EKF"
    } else {
        "MHE"
    }
}

/// The side-by-side table of a comparison, with the paired counts.
pub fn format_comparison(cmp: &Comparison) -> String {
    let (m, e) = (&cmp.mhe.summary, &cmp.ekf.summary);
    let mut out = String::new();
    let last = m.first_seed + m.runs as u64 - 1;
    let _ = writeln!(
        out,
        "MHE vs EKF: scenario {}, seeds {}..={} ({} runs each)",
        m.scenario, m.first_seed, last, m.runs
    );
    let _ = writeln!(
        out,
        "  {:<28} {:>21} {:>21}",
        "", "MHE mean / median", "EKF mean / median"
    );
    let row = |out: &mut String, label: &str, a: &Stats, b: &Stats| {
        let _ = writeln!(
            out,
            "  {label:<28} {:>10} {:>10} {:>10} {:>10}",
            num(a.mean),
            num(a.median),
            num(b.mean),
            num(b.median)
        );
    };
    let _ = writeln!(
        out,
        "  {:<28} {:>21} {:>21}",
        "reached the goal",
        format!("{:.1} %", 100.0 * m.success_rate),
        format!("{:.1} %", 100.0 * e.success_rate)
    );
    row(
        &mut out,
        "final truth-goal distance",
        &m.final_truth_distance,
        &e.final_truth_distance,
    );
    row(
        &mut out,
        "final estimation error",
        &m.final_estimation_error,
        &e.final_estimation_error,
    );
    row(&mut out, "RMSE px (m)", &m.rmse[0], &e.rmse[0]);
    row(&mut out, "RMSE py (m)", &m.rmse[1], &e.rmse[1]);
    row(&mut out, "RMSE theta (rad)", &m.rmse[2], &e.rmse[2]);
    row(&mut out, "steps", &m.steps, &e.steps);
    let _ = writeln!(
        out,
        "  {:<28} {:>21} {:>21}",
        "estimator time p50 / p99",
        format!(
            "{} / {}",
            time(cmp.mhe.timing.estimator_time.p50),
            time(cmp.mhe.timing.estimator_time.p99)
        ),
        format!(
            "{} / {}",
            time(cmp.ekf.timing.estimator_time.p50),
            time(cmp.ekf.timing.estimator_time.p99)
        )
    );
    let _ = writeln!(
        out,
        "  {:<28} {:>21} {:>21}",
        "estimator fallbacks", m.estimator_fallbacks, e.estimator_fallbacks
    );
    let p = &cmp.paired;
    let _ = writeln!(
        out,
        "  seed by seed ({} seeds), smaller is better, MHE / EKF wins:",
        p.seeds
    );
    for (label, c) in [
        ("final truth-goal distance", p.final_truth_distance),
        ("final estimation error", p.final_estimation_error),
        ("position RMSE", p.position_rmse),
        ("heading RMSE", p.heading_rmse),
    ] {
        let _ = writeln!(out, "    {label:<26} {:>5} / {:<5}", c[0], c[1]);
    }
    let _ = writeln!(
        out,
        "    {:<26} {:>5} / {:<5}",
        "reached the goal (only)", p.reached_goal[0], p.reached_goal[1]
    );
    out
}

// ---------------------------------------------------------------------------------------
// The distributions figure: histograms of the per-run results, one series per result.

/// Pixel size `(width, height)` of the distributions figure.
pub const FIGURE_SIZE: (u32, u32) = (1200, 790);

/// The family the figure's text uses: the report's bundled font.
use crate::report::common::{ensure_font, FONT};
const BINS: usize = 24;
const SUPERSAMPLE: u32 = 2;

type Metric = (&'static str, fn(&RunOutcome) -> f64);

const METRICS: [Metric; 6] = [
    ("final truth-goal distance (m)", |o| o.final_truth_distance),
    ("final estimation error", |o| o.final_estimation_error),
    ("RMSE px (m)", |o| o.rmse[0]),
    ("RMSE py (m)", |o| o.rmse[1]),
    ("RMSE theta (rad)", |o| o.rmse[2]),
    ("steps", |o| o.steps as f64),
];

/// One panel's histograms: the bin range, the counts per series, and how many values of
/// each series lie above the range (drawn in the last bin).
struct Histogram {
    lo: f64,
    hi: f64,
    counts: Vec<Vec<usize>>,
    above: Vec<usize>,
}

fn histogram(values: &[Vec<f64>]) -> Histogram {
    let mut all: Vec<f64> = values.iter().flatten().copied().collect();
    all.sort_by(f64::total_cmp);
    let (lo, hi) = if all.is_empty() {
        (0.0, 1.0)
    } else {
        let lo = all[0].min(0.0);
        // Far outliers (beyond 1.5 times the 99th percentile's span) would squash the
        // rest: the range then ends at the 99th percentile, and what lies above is counted
        // in the last bin and noted in the title.
        let max = all[all.len() - 1];
        let p99 = quantile(&all, 0.99);
        let hi = if max - lo > 1.5 * (p99 - lo) {
            p99
        } else {
            max
        }
        .max(lo);
        if hi - lo <= 1e-12 * (1.0 + lo.abs()) {
            (lo, lo + 1.0_f64.max(lo.abs() * 0.1))
        } else {
            (lo, hi + (hi - lo) * 1e-9)
        }
    };
    let width = (hi - lo) / BINS as f64;
    let mut counts = vec![vec![0usize; BINS]; values.len()];
    let mut above = vec![0usize; values.len()];
    for (series, vals) in values.iter().enumerate() {
        for &v in vals {
            let bin = ((v - lo) / width).floor();
            let bin = if bin >= BINS as f64 {
                above[series] += 1;
                BINS - 1
            } else {
                bin.max(0.0) as usize
            };
            counts[series][bin] += 1;
        }
    }
    Histogram {
        lo,
        hi,
        counts,
        above,
    }
}

fn series_color(i: usize) -> RGBColor {
    [palette::TRUTH, palette::ESTIMATE, palette::MEASURED][i % 3]
}

fn text(size: f64, s: u32) -> TextStyle<'static> {
    let mut style = TextStyle::from((FONT, size * f64::from(s)).into_font());
    style.color = palette::INK.to_backend_color();
    style
}

fn draw_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> ReportError {
    ReportError::Draw {
        figure: FIGURE_NAME.to_string(),
        message: e.to_string(),
    }
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    results: &[&MonteCarloResult],
    s: u32,
) -> Result<(), ReportError> {
    root.fill(&palette::PAPER).map_err(draw_error)?;
    let first = &results[0].summary;
    let names: Vec<String> = results
        .iter()
        .map(|r| {
            format!(
                "{} ({:.0} % reached the goal)",
                estimator_label(&r.summary.estimator),
                100.0 * r.summary.success_rate
            )
        })
        .collect();
    let title = format!(
        "Monte Carlo: scenario {}, {} seeds from {}",
        first.scenario, first.runs, first.first_seed
    );
    let (top, rest) = root.split_vertically(46 * s);
    let (legend, rest) = rest.split_vertically(30 * s);
    let (w, h) = top.dim_in_pixel();
    let centre = plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Center,
        plotters::style::text_anchor::VPos::Center,
    );
    top.draw_text(
        &title,
        &text(24.0, s).pos(centre),
        (w as i32 / 2, h as i32 / 2),
    )
    .map_err(draw_error)?;
    // The legend: one coloured patch and label per series, centred.
    let left_mid = plotters::style::text_anchor::Pos::new(
        plotters::style::text_anchor::HPos::Left,
        plotters::style::text_anchor::VPos::Center,
    );
    let label_style = text(17.0, s).pos(left_mid);
    let widths: Vec<i32> = names
        .iter()
        .map(|n| {
            legend
                .estimate_text_size(n, &label_style)
                .map_or(n.len() as i32 * 9 * s as i32, |(w, _)| w as i32)
        })
        .collect();
    let (patch, gap, entry_gap) = (26 * s as i32, 8 * s as i32, 34 * s as i32);
    let total: i32 =
        widths.iter().map(|w| patch + gap + w).sum::<i32>() + entry_gap * (names.len() as i32 - 1);
    let (lw, lh) = legend.dim_in_pixel();
    let mut x = (lw as i32 - total) / 2;
    let cy = lh as i32 / 2;
    for (i, (name, width)) in names.iter().zip(&widths).enumerate() {
        let color = series_color(i);
        let rect = [(x, cy - 7 * s as i32), (x + patch, cy + 7 * s as i32)];
        legend
            .draw(&Rectangle::new(rect, color.mix(0.5).filled()))
            .map_err(draw_error)?;
        legend
            .draw(&Rectangle::new(rect, color.stroke_width(s)))
            .map_err(draw_error)?;
        legend
            .draw_text(name, &label_style, (x + patch + gap, cy))
            .map_err(draw_error)?;
        x += patch + gap + width + entry_gap;
    }
    for (panel, (label, metric)) in rest.split_evenly((2, 3)).iter().zip(METRICS) {
        let values: Vec<Vec<f64>> = results
            .iter()
            .map(|r| {
                r.runs
                    .iter()
                    .map(|run| &run.outcome)
                    .filter(|o| o.error.is_none())
                    .map(metric)
                    .filter(|v| v.is_finite())
                    .collect()
            })
            .collect();
        let hist = histogram(&values);
        let top_count = hist
            .counts
            .iter()
            .flatten()
            .copied()
            .max()
            .unwrap_or(0)
            .max(1);
        let above: usize = hist.above.iter().sum();
        let caption = if above > 0 {
            format!("{label} (+{above} off scale, in the last bin)")
        } else {
            label.to_string()
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(caption, text(17.0, s))
            .margin(8 * s)
            .margin_right(22 * s)
            .x_label_area_size(34 * s)
            .y_label_area_size(52 * s)
            .build_cartesian_2d(hist.lo..hist.hi, 0.0..(top_count as f64 * 1.08))
            .map_err(draw_error)?;
        chart
            .configure_mesh()
            .bold_line_style(palette::GRID.stroke_width(s))
            .light_line_style(palette::GRID_LIGHT.stroke_width(s))
            .axis_style(palette::INK.stroke_width(s))
            .label_style(text(14.0, s))
            .set_all_tick_mark_size(4 * s)
            .max_light_lines(0)
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|v| fmt_tick(*v))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(draw_error)?;
        let width = (hist.hi - hist.lo) / BINS as f64;
        for (series, counts) in hist.counts.iter().enumerate() {
            let color = series_color(series);
            let fill = color
                .mix(if results.len() > 1 { 0.35 } else { 0.6 })
                .filled();
            chart
                .draw_series(
                    counts
                        .iter()
                        .enumerate()
                        .filter(|(_, &c)| c > 0)
                        .map(|(b, &c)| {
                            let x0 = hist.lo + b as f64 * width;
                            Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], fill)
                        }),
                )
                .map_err(draw_error)?;
            chart
                .draw_series(
                    counts
                        .iter()
                        .enumerate()
                        .filter(|(_, &c)| c > 0)
                        .map(|(b, &c)| {
                            let x0 = hist.lo + b as f64 * width;
                            Rectangle::new(
                                [(x0, 0.0), (x0 + width, c as f64)],
                                color.stroke_width(s),
                            )
                        }),
                )
                .map_err(draw_error)?;
        }
    }
    root.present().map_err(draw_error)?;
    Ok(())
}

/// A tick label with at most 3 significant digits.
fn fmt_tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-3..5).contains(&mag) {
        return format!("{v:.1e}");
    }
    let decimals = (2 - mag).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Renders the distributions figure of one result, or of several overlaid (one colour
/// each, as in a comparison), as PNG bytes and SVG text. The figure shows only
/// reproducible numbers, so the same seeds give the same bytes whatever `jobs` was.
pub fn render_figure(results: &[&MonteCarloResult]) -> Result<(Vec<u8>, String), ReportError> {
    if results.is_empty() || results[0].runs.is_empty() {
        return Err(ReportError::NoSteps);
    }
    ensure_font()?;
    let (w, h) = FIGURE_SIZE;
    let k = SUPERSAMPLE;
    let mut big = vec![255u8; (w * k) as usize * (h * k) as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut big, (w * k, h * k)).into_drawing_area();
        draw_figure(&root, results, k)?;
    }
    let rgb = crate::report::common::downsample(&big, w, h, k);
    let png_bytes =
        crate::report::encode::png_rgb(&rgb, w, h).map_err(|message| ReportError::Encode {
            file: format!("{FIGURE_NAME}.png"),
            message,
        })?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw_figure(&root, results, 1)?;
    }
    Ok((png_bytes, svg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_use_finite_values_and_nearest_rank() {
        let s = Stats::of([3.0, 1.0, f64::NAN, 2.0, f64::INFINITY]);
        assert_eq!(s.count, 3);
        assert_eq!((s.mean, s.median, s.p95, s.max), (2.0, 2.0, 3.0, 3.0));
        assert_eq!(Stats::of([]), Stats::default());
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = Stats::of(v);
        assert_eq!((s.median, s.p95, s.max), (51.0, 95.0, 100.0));
    }

    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("say \"x\"\n"), "\"say \"\"x\"\"\n\"");
    }

    #[test]
    fn estimator_names_round_trip() {
        for kind in [EstimatorKind::Mhe, EstimatorKind::Ekf] {
            assert_eq!(parse_estimator(estimator_name(kind)), Ok(kind));
        }
        assert_eq!(parse_estimator(" EKF "), Ok(EstimatorKind::Ekf));
        assert!(parse_estimator("ukf").unwrap_err().contains("\"ukf\""));
    }

    #[test]
    fn histograms_count_every_value_once() {
        let h = histogram(&[vec![0.0, 0.5, 1.0, 100.0], vec![0.25]]);
        let total: usize = h.counts.iter().flatten().sum();
        assert_eq!(total, 5);
        let h = histogram(&[vec![2.0, 2.0]]);
        assert!(h.hi > h.lo);
        assert_eq!(h.counts[0].iter().sum::<usize>(), 2);
        let h = histogram(&[vec![]]);
        assert_eq!((h.lo, h.hi), (0.0, 1.0));
    }

    #[test]
    fn time_percentiles_are_within_the_bin_width() {
        // Times spread over five decades, as solve times are.
        let times: Vec<f64> = (0..20_000)
            .map(|i| 1e-6 * 10f64.powf(5.0 * ((i * 7919) % 20_000) as f64 / 20_000.0))
            .collect();
        let mut h = TimeHistogram::new();
        h.add(&times[..10_000]);
        h.add(&times[10_000..]);
        h.add(&[f64::NAN, -1.0]);
        let p = h.percentiles();
        let mut sorted = times.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(p.solves, 20_000);
        assert_eq!(p.max, sorted[19_999]);
        for (got, q) in [(p.p50, 0.5), (p.p90, 0.9), (p.p99, 0.99)] {
            let exact = quantile(&sorted, q);
            assert!((got / exact - 1.0).abs() < 0.012, "q {q}: {got} vs {exact}");
        }
        let exact_mean = times.iter().sum::<f64>() / 20_000.0;
        assert!((p.mean / exact_mean - 1.0).abs() < 1e-12);
        assert_eq!(
            TimeHistogram::new().percentiles(),
            TimePercentiles::default()
        );
        // Out of range on both sides.
        let mut h = TimeHistogram::new();
        h.add(&[0.0, 1e-12, 5e4]);
        let p = h.percentiles();
        assert_eq!((p.solves, p.max), (3, 5e4));
        assert!(p.p50 <= 1e-9);
    }

    #[test]
    fn ticks() {
        assert_eq!(fmt_tick(0.0123), "0.0123");
        assert_eq!(fmt_tick(12.0), "12");
        assert_eq!(fmt_tick(0.5), "0.5");
        assert_eq!(fmt_tick(1e-5), "1.0e-5");
    }
}
