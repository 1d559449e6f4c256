//! Monte Carlo: one scenario run over many seeds, with statistics, generic over models.
//!
//! [`run`] runs the closed loop ([`crate::scenario::run`], default solver settings) once per
//! seed of a range; each seed's noise is [`Scenario::noise_source`]`(seed)`. With the
//! `rayon` feature (on by default) the seeds run on a pool of `jobs` threads, without it one
//! after the other. A run that fails (an error, or even a panic) becomes an outcome with a
//! typed [`RunError`]; the others go on. Outcomes are kept in seed order and every
//! statistic is computed sequentially from them, so [`MonteCarloResult::outcomes`] and the
//! [`Summary`] are the same, bit for bit, whatever `jobs` is, and the same for a range run
//! in shards ([`MonteCarloResult::merge`]). Wall-clock numbers are kept apart, in
//! [`RunTiming`] and [`TimingSummary`].
//!
//! The statistics follow the model: one RMSE per state, named by the model's state names.
//! [`compare`] runs the same seeds with several estimators. [`Options::bound`] is the hook
//! for a per-run lower bound on the RMSE: when it gives one, the summary adds RMSE / bound
//! statistics. [`cramer_rao_bound`] is one for any scenario, the posterior Cramér-Rao bound
//! along each run's true trajectory (see [`bound_trace`] for what it assumes).
//!
//! ```no_run
//! use recede::montecarlo;
//! use recede::scenario::Scenario;
//!
//! let scenario = Scenario::builtin("seed").unwrap();
//! let result = montecarlo::run(&scenario, 0..100, 2, |_done| {}).unwrap();
//! println!("{} of {} reached the goal", result.summary.reached_goal, result.summary.runs);
//! ```

mod bound;
mod outcome;
mod stats;

use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

pub use bound::{bound_trace, cramer_rao_bound, BoundTrace};
pub use outcome::{empty_summary, RunError, RunOutcome, RunTiming, SeedRun};
pub use stats::{FailureCount, Stats, Summary, TimeHistogram, TimePercentiles, TimingSummary};

use crate::scenario::{EstimatorKind, Scenario, ScenarioError};
use crate::sim::RunRecord;
use outcome::{run_seed, SeedResult};

/// The most runs one Monte Carlo takes (each keeps a row of about 300 bytes).
pub const MAX_RUNS: u64 = 1_000_000;

/// Why a Monte Carlo could not be run.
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
    /// No estimator, or one twice, in a comparison.
    #[error("compare: {0}")]
    Estimators(String),
    /// The thread pool could not be built.
    #[error("could not start {jobs} worker threads: {message}")]
    ThreadPool {
        /// Threads asked for.
        jobs: usize,
        /// What rayon said.
        message: String,
    },
    /// Results that cannot be merged (different scenario, estimator, build or states, or
    /// seeds that overlap or leave a gap).
    #[error("{0}")]
    Mismatch(String),
}

/// A per-run lower bound on the RMSE of each state (in state order), or `None` when it has
/// none for this run: see [`Options::bound`].
pub type BoundFn = dyn Fn(&Scenario, &RunRecord) -> Option<Vec<f64>> + Sync;

/// How to run a Monte Carlo.
#[derive(Clone, Copy, Default)]
pub struct Options<'a> {
    /// Worker threads (0: one per core; ignored without the `rayon` feature).
    pub jobs: usize,
    /// Called after each finished run with its record; its result is the run's
    /// [`RunOutcome::bound_rmse`].
    pub bound: Option<&'a BoundFn>,
}

/// What identifies a Monte Carlo apart from its seeds: results merge only when equal.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunMeta {
    /// The scenario's name.
    pub scenario: String,
    /// A digest of the whole scenario ([`scenario_digest`]).
    pub scenario_digest: String,
    /// The estimator's name.
    pub estimator: String,
    /// The library that ran it.
    pub build: String,
    /// The model's state names.
    pub states: Vec<String>,
}

impl RunMeta {
    /// The description of a Monte Carlo of `scenario`.
    pub fn of(scenario: &Scenario) -> Self {
        Self {
            scenario: scenario.name.clone(),
            scenario_digest: scenario_digest(scenario),
            estimator: estimator_name(scenario.estimator.kind).to_string(),
            build: build_id(),
            states: scenario.model_info().states,
        }
    }
}

/// `recede <version>`: the build a summary records.
pub fn build_id() -> String {
    format!("recede {}", env!("CARGO_PKG_VERSION"))
}

/// A 64-bit FNV-1a digest of every field of `scenario` (its `Debug` text, whose floats
/// round-trip), as 16 hex digits.
pub fn scenario_digest(scenario: &Scenario) -> String {
    let text = format!("{scenario:?}");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// A finished Monte Carlo.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarloResult {
    /// What ran.
    pub meta: RunMeta,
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

    /// A result from its parts (e.g. read back from files); the summary is computed.
    pub fn from_runs(meta: RunMeta, runs: Vec<SeedRun>, timing: TimingSummary) -> Self {
        let first = runs.first().map_or(0, |r| r.outcome.seed);
        let summary = Summary::of(&meta, &runs);
        Self {
            seeds: first..first + runs.len() as u64,
            meta,
            runs,
            summary,
            timing,
        }
    }

    /// Shards of one sweep joined into the result of one run over all their seeds (the
    /// timing aside: wall times add up, see [`TimePercentiles::combine`]). `names[i]` names
    /// shard `i` in errors. The shards must share their [`RunMeta`] and their seed ranges
    /// must follow each other, in any order, without overlap or gap.
    pub fn merge(mut shards: Vec<(String, MonteCarloResult)>) -> Result<Self, MonteCarloError> {
        let Some((first_name, first)) = shards.first() else {
            return Err(MonteCarloError::NoRuns);
        };
        for (name, s) in &shards[1..] {
            if s.meta != first.meta {
                return Err(MonteCarloError::Mismatch(format!(
                    "{first_name} and {name} are not shards of one sweep: {} and {}",
                    describe(&first.meta),
                    describe(&s.meta)
                )));
            }
        }
        shards.sort_by_key(|(_, s)| s.seeds.start);
        for pair in shards.windows(2) {
            let ((a, x), (b, y)) = (&pair[0], &pair[1]);
            if y.seeds.start < x.seeds.end {
                return Err(MonteCarloError::Mismatch(format!(
                    "{a} (seeds {}..={}) and {b} (seeds {}..={}) overlap",
                    x.seeds.start,
                    x.seeds.end - 1,
                    y.seeds.start,
                    y.seeds.end - 1
                )));
            }
            if y.seeds.start > x.seeds.end {
                return Err(MonteCarloError::Mismatch(format!(
                    "seeds {}..={} are missing between {a} and {b}",
                    x.seeds.end,
                    y.seeds.start - 1
                )));
            }
        }
        let meta = shards[0].1.meta.clone();
        let timings: Vec<TimingSummary> = shards.iter().map(|(_, s)| s.timing).collect();
        let timing = TimingSummary {
            jobs: timings.iter().map(|t| t.jobs).max().unwrap_or(0),
            wall_time_s: timings.iter().map(|t| t.wall_time_s).sum(),
            mpc_time: TimePercentiles::combine(
                &timings.iter().map(|t| t.mpc_time).collect::<Vec<_>>(),
            ),
            estimator_time: TimePercentiles::combine(
                &timings.iter().map(|t| t.estimator_time).collect::<Vec<_>>(),
            ),
        };
        let runs = shards.into_iter().flat_map(|(_, s)| s.runs).collect();
        Ok(Self::from_runs(meta, runs, timing))
    }
}

fn describe(m: &RunMeta) -> String {
    format!(
        "scenario {} (digest {}), estimator {}, {}, states [{}]",
        m.scenario,
        m.scenario_digest,
        m.estimator,
        m.build,
        m.states.join(", ")
    )
}

/// The estimators a scenario can run with, by name.
pub const ESTIMATORS: [EstimatorKind; 2] = [EstimatorKind::Mhe, EstimatorKind::Ekf];

/// The estimator named `name` (`mhe`, `ekf`; case and spaces ignored).
pub fn parse_estimator(name: &str) -> Result<EstimatorKind, String> {
    let wanted = name.trim().to_ascii_lowercase();
    ESTIMATORS
        .into_iter()
        .find(|k| estimator_name(*k) == wanted)
        .ok_or_else(|| {
            let known: Vec<String> = ESTIMATORS
                .iter()
                .map(|k| format!("{:?}", estimator_name(*k)))
                .collect();
            format!(
                "unknown estimator {wanted:?}: expected {}",
                known.join(" or ")
            )
        })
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

/// The seeds `first .. first + runs`, or `None` when the range would go past `u64::MAX`.
pub fn checked_seeds(first: u64, runs: u64) -> Option<Range<u64>> {
    first.checked_add(runs).map(|end| first..end)
}

/// Runs `scenario` once per seed of `seeds` on `jobs` worker threads (0: one per core).
///
/// `progress(done)` is called after each run with the number of runs finished so far (1,
/// 2, ..., in completion order; it must be cheap). The scenario is validated first; a run
/// that fails is an outcome with its error, not an error of the whole.
pub fn run(
    scenario: &Scenario,
    seeds: Range<u64>,
    jobs: usize,
    progress: impl Fn(usize) + Sync,
) -> Result<MonteCarloResult, MonteCarloError> {
    run_with(
        scenario,
        seeds,
        &Options {
            jobs,
            ..Options::default()
        },
        progress,
    )
}

/// [`run`] with [`Options`].
pub fn run_with(
    scenario: &Scenario,
    seeds: Range<u64>,
    options: &Options<'_>,
    progress: impl Fn(usize) + Sync,
) -> Result<MonteCarloResult, MonteCarloError> {
    check(scenario, &seeds)?;
    let pool = Pool::new(options.jobs)?;
    let done = AtomicUsize::new(0);
    Ok(run_on(&pool, scenario, seeds, options, &done, &progress))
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

/// The workers: a rayon pool, or (without the `rayon` feature) the calling thread.
struct Pool {
    #[cfg(feature = "rayon")]
    pool: rayon::ThreadPool,
}

impl Pool {
    #[cfg(feature = "rayon")]
    fn new(jobs: usize) -> Result<Self, MonteCarloError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .thread_name(|i| format!("recede-mc-{i}"))
            .build()
            .map_err(|e| MonteCarloError::ThreadPool {
                jobs,
                message: e.to_string(),
            })?;
        Ok(Self { pool })
    }

    #[cfg(not(feature = "rayon"))]
    fn new(_jobs: usize) -> Result<Self, MonteCarloError> {
        Ok(Self {})
    }

    fn threads(&self) -> usize {
        #[cfg(feature = "rayon")]
        return self.pool.current_num_threads();
        #[cfg(not(feature = "rayon"))]
        1
    }

    /// `work(seed)` for every seed, the results in seed order.
    fn map(&self, seeds: Range<u64>, work: impl Fn(u64) -> SeedRun + Sync) -> Vec<SeedRun> {
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            let seeds: Vec<u64> = seeds.collect();
            // One seed per task: runs differ in length, so let idle workers steal.
            self.pool
                .install(|| seeds.into_par_iter().with_max_len(1).map(&work).collect())
        }
        #[cfg(not(feature = "rayon"))]
        seeds.map(work).collect()
    }
}

fn run_on(
    pool: &Pool,
    scenario: &Scenario,
    seeds: Range<u64>,
    options: &Options<'_>,
    done: &AtomicUsize,
    progress: &(impl Fn(usize) + Sync),
) -> MonteCarloResult {
    let meta = RunMeta::of(scenario);
    let states = meta.states.len();
    let started = Instant::now();
    let histograms = Mutex::new([TimeHistogram::new(), TimeHistogram::new()]);
    let runs = pool.map(seeds.clone(), |seed| {
        let r: SeedResult = run_seed(scenario, states, seed, options);
        {
            let mut h = histograms.lock().unwrap_or_else(|e| e.into_inner());
            h[0].add(&r.mpc_times);
            h[1].add(&r.estimator_times);
        }
        progress(done.fetch_add(1, Ordering::Relaxed) + 1);
        r.run
    });
    let h = histograms.into_inner().unwrap_or_else(|e| e.into_inner());
    let summary = Summary::of(&meta, &runs);
    MonteCarloResult {
        meta,
        seeds,
        runs,
        summary,
        timing: TimingSummary {
            jobs: pool.threads(),
            wall_time_s: started.elapsed().as_secs_f64(),
            mpc_time: h[0].percentiles(),
            estimator_time: h[1].percentiles(),
        },
    }
}

/// The same seeds with several estimators.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// One Monte Carlo per estimator, in the order asked for.
    pub results: Vec<MonteCarloResult>,
    /// Seed by seed: how often each estimator did best (same order).
    pub wins: Vec<Wins>,
    /// Seeds where every estimator's run finished: the seeds `wins` covers.
    pub seeds_compared: usize,
}

/// Seed by seed, over the seeds where every estimator's run finished: on how many this
/// estimator was strictly the best (smallest value; a tie is nobody's).
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize)]
pub struct Wins {
    /// The estimator.
    pub estimator: String,
    /// Final ground-truth distance to the goal.
    pub final_truth_distance: usize,
    /// Final estimation error.
    pub final_estimation_error: usize,
    /// RMSE of each state (in state order).
    pub rmse: Vec<usize>,
    /// Seeds where it alone reached the goal.
    pub reached_goal_alone: usize,
}

impl Comparison {
    /// Compares `results` (Monte Carlos of the same seeds), seed by seed.
    pub fn of(results: Vec<MonteCarloResult>) -> Self {
        let nx = results.first().map_or(0, |r| r.meta.states.len());
        let mut wins: Vec<Wins> = results
            .iter()
            .map(|r| Wins {
                estimator: r.meta.estimator.clone(),
                rmse: vec![0; nx],
                ..Wins::default()
            })
            .collect();
        let n = results.iter().map(|r| r.runs.len()).min().unwrap_or(0);
        let mut compared = 0;
        for i in 0..n {
            let row: Vec<&RunOutcome> = results.iter().map(|r| &r.runs[i].outcome).collect();
            if row.iter().any(|o| !o.finished()) {
                continue;
            }
            compared += 1;
            let best = |f: &dyn Fn(&RunOutcome) -> f64| -> Option<usize> {
                let values: Vec<f64> = row.iter().map(|o| f(o)).collect();
                let (k, v) = values
                    .iter()
                    .enumerate()
                    .min_by(|a, b| a.1.total_cmp(b.1))?;
                let unique = values
                    .iter()
                    .enumerate()
                    .all(|(j, w)| j == k || w.total_cmp(v).is_gt());
                unique.then_some(k)
            };
            if let Some(k) = best(&|o| o.summary.final_truth_distance) {
                wins[k].final_truth_distance += 1;
            }
            if let Some(k) = best(&|o| o.final_estimation_error) {
                wins[k].final_estimation_error += 1;
            }
            for s in 0..nx {
                if let Some(k) = best(&|o| o.summary.rmse.get(s).copied().unwrap_or(f64::NAN)) {
                    wins[k].rmse[s] += 1;
                }
            }
            let reached: Vec<usize> = (0..row.len())
                .filter(|&k| row[k].summary.reached_goal)
                .collect();
            if let [k] = reached[..] {
                wins[k].reached_goal_alone += 1;
            }
        }
        Self {
            results,
            wins,
            seeds_compared: compared,
        }
    }
}

/// Runs the seeds of `seeds` with each of `estimators` (overriding the scenario's, in that
/// order) on one pool of `jobs` threads. `progress(done)` counts runs of all of them, up to
/// `estimators.len() * seeds.len()`.
pub fn compare(
    scenario: &Scenario,
    estimators: &[EstimatorKind],
    seeds: Range<u64>,
    options: &Options<'_>,
    progress: impl Fn(usize) + Sync,
) -> Result<Comparison, MonteCarloError> {
    check_estimators(estimators)?;
    let scenarios: Vec<Scenario> = estimators
        .iter()
        .map(|&k| with_estimator(scenario, k))
        .collect();
    for s in &scenarios {
        check(s, &seeds)?;
    }
    let pool = Pool::new(options.jobs)?;
    let done = AtomicUsize::new(0);
    let results = scenarios
        .iter()
        .map(|s| run_on(&pool, s, seeds.clone(), options, &done, &progress))
        .collect();
    Ok(Comparison::of(results))
}

/// At least one estimator, none twice.
pub fn check_estimators(estimators: &[EstimatorKind]) -> Result<(), MonteCarloError> {
    if estimators.is_empty() {
        return Err(MonteCarloError::Estimators("no estimator given".into()));
    }
    for (i, k) in estimators.iter().enumerate() {
        if estimators[..i].contains(k) {
            return Err(MonteCarloError::Estimators(format!(
                "{} is listed twice",
                estimator_name(*k)
            )));
        }
    }
    Ok(())
}
