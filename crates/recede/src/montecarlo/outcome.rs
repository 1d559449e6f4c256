//! One seed's run condensed: its reproducible [`RunOutcome`] and its wall-clock
//! [`RunTiming`].

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use serde::Serialize;

use super::Options;
use crate::scenario::Scenario;
use crate::sim::record::{Percentiles, RunSummary, StepRecord};
use crate::sim::{LoopSettings, RunRecord};

/// Why one seed's run failed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, thiserror::Error)]
pub enum RunError {
    /// The noise source or the closed loop returned an error (its text).
    #[error("{0}")]
    Sim(String),
    /// The run panicked (the panic message); a bug, caught so the other seeds go on.
    #[error("panic: {0}")]
    Panic(String),
}

impl RunError {
    /// Reads the text [`Display`](std::fmt::Display) writes back (`panic: ...` is a
    /// [`RunError::Panic`], anything else a [`RunError::Sim`]): for files written earlier.
    pub fn from_text(text: &str) -> Self {
        match text.strip_prefix("panic: ") {
            Some(message) => Self::Panic(message.to_string()),
            None => Self::Sim(text.to_string()),
        }
    }
}

/// What one seed's run gave: everything here is reproducible (no wall-clock time).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunOutcome {
    /// The seed of the noise.
    pub seed: u64,
    /// The run's summary, with its wall-clock fields (`mpc_time`, `estimator_time`) zeroed:
    /// they are in [`RunTiming`]. All zeros (and one zero RMSE per state) when the run failed.
    pub summary: RunSummary,
    /// Distance from the final estimate to the final ground truth (angles wrapped).
    pub final_estimation_error: f64,
    /// How many NaN or infinite numbers the run's records and summary hold (0 expected).
    pub non_finite: usize,
    /// The per-state RMSE a lower bound (e.g. a posterior Cramer-Rao bound) allows for this
    /// run, in the order of the state names, when [`Options::bound`] computed one.
    pub bound_rmse: Option<Vec<f64>>,
    /// Why the run failed, when it did.
    pub error: Option<RunError>,
}

impl RunOutcome {
    /// Whether the run finished (reached the goal or not) without an error.
    pub fn finished(&self) -> bool {
        self.error.is_none()
    }

    /// The outcome of a run of `states` states that failed with `error`.
    pub fn failed(seed: u64, states: usize, error: RunError) -> Self {
        Self {
            seed,
            summary: empty_summary(states),
            final_estimation_error: 0.0,
            non_finite: 0,
            bound_rmse: None,
            error: Some(error),
        }
    }
}

/// A summary of zeros with `states` RMSE entries.
pub fn empty_summary(states: usize) -> RunSummary {
    RunSummary {
        steps: 0,
        reached_goal: false,
        final_time: 0.0,
        final_estimate_distance: 0.0,
        final_truth_distance: 0.0,
        rmse: vec![0.0; states],
        mpc_time: Percentiles::default(),
        estimator_time: Percentiles::default(),
        mpc_iterations: Percentiles::default(),
        estimator_iterations: Percentiles::default(),
        mpc_fallbacks: 0,
        estimator_fallbacks: 0,
    }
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

/// What a worker returns for a seed: the row, and every solve time (for the totals).
pub(super) struct SeedResult {
    pub(super) run: SeedRun,
    pub(super) mpc_times: Vec<f64>,
    pub(super) estimator_times: Vec<f64>,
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

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".to_string()
    }
}

/// Runs `scenario` (of `states` states) once with the noise of `seed` and condenses it.
pub(super) fn run_seed(
    scenario: &Scenario,
    states: usize,
    seed: u64,
    options: &Options<'_>,
) -> SeedResult {
    let started = Instant::now();
    let output = catch_unwind(AssertUnwindSafe(|| -> Result<_, RunError> {
        let mut noise = scenario
            .noise_source(seed)
            .map_err(|e| RunError::Sim(e.to_string()))?;
        let record: RunRecord =
            crate::scenario::run(scenario, &mut noise, &LoopSettings::default())
                .map_err(|e| RunError::Sim(e.to_string()))?;
        let bound = options.bound.and_then(|f| f(scenario, &record));
        Ok((record, bound))
    }));
    let wall_time_s = started.elapsed().as_secs_f64();
    let failed = |error| SeedResult {
        run: SeedRun {
            outcome: RunOutcome::failed(seed, states, error),
            timing: RunTiming::default(),
        },
        mpc_times: Vec::new(),
        estimator_times: Vec::new(),
    };
    let (out, bound_rmse) = match output {
        Ok(Ok(out)) => out,
        Ok(Err(e)) => return failed(e),
        Err(payload) => return failed(RunError::Panic(panic_text(payload.as_ref()))),
    };
    let non_finite = out.steps.iter().map(step_non_finite).sum::<usize>()
        + summary_non_finite(&out.summary)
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
    let final_estimation_error = out.final_estimation_error();
    let mut summary = out.summary;
    let timing = RunTiming {
        mpc_time: std::mem::take(&mut summary.mpc_time),
        estimator_time: std::mem::take(&mut summary.estimator_time),
        wall_time_s,
    };
    summary.rmse.resize(states, 0.0);
    SeedResult {
        run: SeedRun {
            outcome: RunOutcome {
                seed,
                summary,
                final_estimation_error,
                non_finite,
                bound_rmse,
                error: None,
            },
            timing,
        },
        mpc_times,
        estimator_times,
    }
}
