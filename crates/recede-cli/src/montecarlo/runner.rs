//! Running the seeds: one closed loop per seed on a thread pool, condensed into rows.

use super::*;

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
        finished: ok.len(),
        failures: failure_counts(runs),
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

/// Each distinct error text with the number of runs that failed with it, most frequent
/// first (then in text order).
fn failure_counts(runs: &[SeedRun]) -> Vec<FailureCount> {
    let mut counts: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for r in runs {
        if let Some(e) = r.outcome.error.as_deref() {
            *counts.entry(e).or_default() += 1;
        }
    }
    let mut out: Vec<FailureCount> = counts
        .into_iter()
        .map(|(reason, runs)| FailureCount {
            reason: reason.to_string(),
            runs,
        })
        .collect();
    out.sort_by(|a, b| b.runs.cmp(&a.runs).then_with(|| a.reason.cmp(&b.reason)));
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    fn finished(seed: u64, distance: f64) -> SeedRun {
        let mut run = failed(seed, String::new()).run;
        run.outcome.error = None;
        run.outcome.reached_goal = false;
        run.outcome.steps = 40;
        run.outcome.final_truth_distance = distance;
        run
    }

    fn result(runs: Vec<SeedRun>) -> MonteCarloResult {
        let scenario = Scenario::builtin("workshop").unwrap();
        let seeds = 0..runs.len() as u64;
        let summary = summarize(&scenario, &seeds, &runs);
        MonteCarloResult {
            scenario,
            seeds,
            runs,
            summary,
            timing: TimingSummary::default(),
        }
    }

    #[test]
    fn failed_runs_are_counted_by_reason_and_left_out_of_the_statistics() {
        let r = result(vec![
            failed(0, "num_path: too many".into()).run,
            finished(1, 0.25),
            failed(2, "num_path: too many".into()).run,
            failed(3, "panic: index out of bounds".into()).run,
        ]);
        let s = &r.summary;
        assert_eq!((s.runs, s.errors, s.panics, s.finished), (4, 3, 1, 1));
        assert_eq!(s.failures.len(), 2);
        assert_eq!(
            (s.failures[0].reason.as_str(), s.failures[0].runs),
            ("num_path: too many", 2)
        );
        assert_eq!(s.failures[1].runs, 1);
        // The failed runs' zeros are in no statistic.
        assert_eq!(s.final_truth_distance.count, 1);
        assert_eq!(s.final_truth_distance.mean, 0.25);
        assert_eq!(s.steps.median, 40.0);
        let table = format_table(&r);
        assert!(table.contains("FAILED: 3 of 4 runs (1 panics)"), "{table}");
        assert!(table.contains("2 x num_path: too many"), "{table}");
        assert!(table.contains("per run (1 finished)"), "{table}");
        assert!(table.contains("0.2500"), "{table}");
    }

    #[test]
    fn when_every_run_fails_there_are_no_statistics_to_misread() {
        let r = result(vec![
            failed(0, "boom".into()).run,
            failed(1, "boom".into()).run,
        ]);
        let table = format_table(&r);
        assert!(table.contains("FAILED: 2 of 2 runs"), "{table}");
        assert!(table.contains("no run finished"), "{table}");
        assert!(!table.contains("final truth-goal distance"), "{table}");
        let json: serde_json::Value = serde_json::from_str(&summary_json(&r).unwrap()).unwrap();
        assert_eq!(json["finished"], 0);
        assert!(json["final_truth_distance"]["mean"].is_null(), "{json}");
        assert_eq!(json["final_truth_distance"]["count"], 0);
        assert_eq!(json["failures"][0]["runs"], 2);
    }
}
