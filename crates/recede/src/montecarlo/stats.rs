//! Statistics: of a per-run quantity ([`Stats`]), of solve times over every solve
//! ([`TimePercentiles`], from a bounded [`TimeHistogram`]), and of a whole Monte Carlo
//! ([`Summary`]).

use serde::Serialize;

use super::outcome::{RunError, RunOutcome, SeedRun};
use super::RunMeta;
use crate::sim::record::Percentiles;

/// Count, mean, and the [`Percentiles`] (median, 90th percentile, maximum, nearest rank) of
/// the finite values of a per-run quantity. With no value (every run failed) the count is 0
/// and `summary.json` has nulls.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// How many finite values the statistics cover.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Median, 90th percentile and maximum.
    pub percentiles: Percentiles,
}

impl Stats {
    /// The statistics of the finite values of `values` (all zero when there are none).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Self::default();
        }
        Self {
            count: v.len(),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            percentiles: Percentiles::of(&v),
        }
    }

    /// The median.
    pub fn median(&self) -> f64 {
        self.percentiles.median
    }
}

impl Serialize for Stats {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let value = |v: f64| (self.count > 0).then_some(v);
        let mut s = serializer.serialize_struct("Stats", 5)?;
        s.serialize_field("count", &self.count)?;
        s.serialize_field("mean", &value(self.mean))?;
        s.serialize_field("median", &value(self.percentiles.median))?;
        s.serialize_field("p90", &value(self.percentiles.p90))?;
        s.serialize_field("max", &value(self.percentiles.max))?;
        s.end()
    }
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
pub struct TimeHistogram {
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

impl Default for TimeHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl TimeHistogram {
    /// An empty histogram.
    pub fn new() -> Self {
        Self {
            counts: vec![0; HIST_DECADES * HIST_PER_DECADE as usize + 1],
            solves: 0,
            sum: 0.0,
            max: 0.0,
        }
    }

    /// Adds `times` (s); negative and non-finite ones are skipped.
    pub fn add(&mut self, times: &[f64]) {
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

    /// The percentiles of every time added so far.
    pub fn percentiles(&self) -> TimePercentiles {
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

impl TimePercentiles {
    /// Several shards' solve times as one: the count, mean and maximum exact, the
    /// percentiles the solve-weighted mean of the shards' (approximate).
    pub fn combine(parts: &[TimePercentiles]) -> Self {
        let solves: usize = parts.iter().map(|p| p.solves).sum();
        if solves == 0 {
            return Self::default();
        }
        let weighted = |f: fn(&TimePercentiles) -> f64| {
            parts.iter().map(|p| f(p) * p.solves as f64).sum::<f64>() / solves as f64
        };
        Self {
            solves,
            mean: weighted(|p| p.mean),
            p50: weighted(|p| p.p50),
            p90: weighted(|p| p.p90),
            p99: weighted(|p| p.p99),
            max: parts.iter().map(|p| p.max).fold(0.0, f64::max),
        }
    }
}

/// The statistics of a Monte Carlo: everything reproducible, the same whatever `jobs` is,
/// and the same for a sweep run in shards and merged.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The scenario's name.
    pub scenario: String,
    /// A digest of the whole scenario (estimator included): shards merge only when equal.
    pub scenario_digest: String,
    /// The estimator (`mhe` or `ekf`).
    pub estimator: String,
    /// The library that ran it (`recede <version>`).
    pub build: String,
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
    /// Distance from the final ground truth to the goal (the controller and the estimator
    /// together).
    pub final_truth_distance: Stats,
    /// Distance from the final estimate to the goal.
    pub final_estimate_distance: Stats,
    /// Distance from the final estimate to the final ground truth.
    pub final_estimation_error: Stats,
    /// The model's state names: the order of `rmse`.
    pub states: Vec<String>,
    /// RMSE of each state over each run.
    pub rmse: Vec<Stats>,
    /// The run's bound on the RMSE of each state ([`RunOutcome::bound_rmse`]), over the runs
    /// that have one (absent when none has).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bound_rmse: Option<Vec<Stats>>,
    /// RMSE divided by the run's bound, per state, over the runs that have a bound (absent
    /// when none has). The bound is on the expected squared error, so an estimator at it
    /// has a mean `(RMSE / bound)^2` of 1 and a mean of this ratio somewhat below 1
    /// (Jensen's inequality; about 0.9 on the seed task, where a run's errors are strongly
    /// correlated from step to step).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rmse_over_bound: Option<Vec<Stats>>,
    /// `(RMSE / bound)^2` per state, over the runs that have a bound (absent when none has):
    /// the ratio to read against the limit. Its mean is 1 for an estimator at the bound and
    /// above 1 for one short of it, up to its sampling error (about its spread over the
    /// square root of the count).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub squared_rmse_over_bound: Option<Vec<Stats>>,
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
    /// Wall-clock time of the whole Monte Carlo, s (of a merge: the shards' sum).
    pub wall_time_s: f64,
    /// Every MPC solve of every run.
    pub mpc_time: TimePercentiles,
    /// Every estimator solve of every run.
    pub estimator_time: TimePercentiles,
}

impl Summary {
    /// The statistics of `runs` (in seed order, from `runs[0]`'s seed), of a Monte Carlo
    /// described by `meta`. Failed runs are counted by reason and left out of every
    /// statistic.
    pub fn of(meta: &RunMeta, runs: &[SeedRun]) -> Self {
        let ok: Vec<&RunOutcome> = runs
            .iter()
            .map(|r| &r.outcome)
            .filter(|o| o.finished())
            .collect();
        let stats = |f: &dyn Fn(&RunOutcome) -> f64| Stats::of(ok.iter().map(|o| f(o)));
        let reached = ok.iter().filter(|o| o.summary.reached_goal).count();
        let n = runs.len();
        let nx = meta.states.len();
        let bounded: Vec<(&RunOutcome, &Vec<f64>)> = ok
            .iter()
            .filter_map(|o| o.bound_rmse.as_ref().map(|b| (*o, b)))
            .collect();
        let bound_rmse = (!bounded.is_empty()).then(|| {
            (0..nx)
                .map(|i| {
                    Stats::of(
                        bounded
                            .iter()
                            .map(|(_, b)| b.get(i).copied().unwrap_or(f64::NAN)),
                    )
                })
                .collect()
        });
        let ratio = |o: &RunOutcome, b: &[f64], i: usize| {
            o.summary.rmse.get(i).copied().unwrap_or(f64::NAN)
                / b.get(i).copied().unwrap_or(f64::NAN)
        };
        let ratio_stats = |power: i32| -> Option<Vec<Stats>> {
            (!bounded.is_empty()).then(|| {
                (0..nx)
                    .map(|i| Stats::of(bounded.iter().map(|(o, b)| ratio(o, b, i).powi(power))))
                    .collect()
            })
        };
        let rmse_over_bound = ratio_stats(1);
        let squared_rmse_over_bound = ratio_stats(2);
        Summary {
            scenario: meta.scenario.clone(),
            scenario_digest: meta.scenario_digest.clone(),
            estimator: meta.estimator.clone(),
            build: meta.build.clone(),
            first_seed: runs.first().map_or(0, |r| r.outcome.seed),
            runs: n,
            reached_goal: reached,
            success_rate: if n > 0 {
                reached as f64 / n as f64
            } else {
                0.0
            },
            errors: n - ok.len(),
            finished: ok.len(),
            failures: failure_counts(runs),
            panics: runs
                .iter()
                .filter(|r| matches!(r.outcome.error, Some(RunError::Panic(_))))
                .count(),
            non_finite_runs: ok.iter().filter(|o| o.non_finite > 0).count(),
            final_truth_distance: stats(&|o| o.summary.final_truth_distance),
            final_estimate_distance: stats(&|o| o.summary.final_estimate_distance),
            final_estimation_error: stats(&|o| o.final_estimation_error),
            states: meta.states.clone(),
            rmse: (0..nx)
                .map(|i| stats(&|o| o.summary.rmse.get(i).copied().unwrap_or(f64::NAN)))
                .collect(),
            bound_rmse,
            rmse_over_bound,
            squared_rmse_over_bound,
            steps: stats(&|o| o.summary.steps as f64),
            mpc_iterations_median: stats(&|o| o.summary.mpc_iterations.median),
            estimator_iterations_median: stats(&|o| o.summary.estimator_iterations.median),
            mpc_fallbacks: ok.iter().map(|o| o.summary.mpc_fallbacks).sum(),
            estimator_fallbacks: ok.iter().map(|o| o.summary.estimator_fallbacks).sum(),
            runs_with_mpc_fallback: ok.iter().filter(|o| o.summary.mpc_fallbacks > 0).count(),
            runs_with_estimator_fallback: ok
                .iter()
                .filter(|o| o.summary.estimator_fallbacks > 0)
                .count(),
        }
    }
}

/// Each distinct error text with the number of runs that failed with it, most frequent
/// first (then in text order).
fn failure_counts(runs: &[SeedRun]) -> Vec<FailureCount> {
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    for r in runs {
        if let Some(e) = &r.outcome.error {
            *counts.entry(e.to_string()).or_default() += 1;
        }
    }
    let mut out: Vec<FailureCount> = counts
        .into_iter()
        .map(|(reason, runs)| FailureCount { reason, runs })
        .collect();
    out.sort_by(|a, b| b.runs.cmp(&a.runs).then_with(|| a.reason.cmp(&b.reason)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `q` quantile of sorted `v` (nearest rank, as [`Percentiles::of`]).
    fn quantile(v: &[f64], q: f64) -> f64 {
        v[((v.len() - 1) as f64 * q).round() as usize]
    }

    #[test]
    fn stats_use_finite_values_and_nearest_rank() {
        let s = Stats::of([3.0, 1.0, f64::NAN, 2.0, f64::INFINITY]);
        assert_eq!(s.count, 3);
        let p = s.percentiles;
        assert_eq!((s.mean, p.median, p.p90, p.max), (2.0, 2.0, 3.0, 3.0));
        assert_eq!(Stats::of([]), Stats::default());
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let p = Stats::of(v).percentiles;
        assert_eq!((p.median, p.p90, p.max), (51.0, 90.0, 100.0));
    }

    #[test]
    fn combined_time_percentiles_keep_exact_counts_and_maxima() {
        let a = TimePercentiles {
            solves: 1,
            mean: 1.0,
            p50: 1.0,
            p90: 1.0,
            p99: 1.0,
            max: 1.0,
        };
        let b = TimePercentiles {
            solves: 3,
            mean: 3.0,
            p50: 2.0,
            p90: 3.0,
            p99: 4.0,
            max: 5.0,
        };
        let c = TimePercentiles::combine(&[a, b, TimePercentiles::default()]);
        assert_eq!((c.solves, c.mean, c.p50, c.max), (4, 2.5, 1.75, 5.0));
        assert_eq!(TimePercentiles::combine(&[]), TimePercentiles::default());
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
}
