//! The terminal tables of a Monte Carlo and of a comparison.

use std::fmt::Write as _;

use super::*;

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
    let cell = |v: f64| if s.count > 0 { num(v) } else { "-".to_string() };
    let _ = writeln!(
        out,
        "  {label:<28} {:>10} {:>10} {:>10} {:>10}",
        cell(s.mean),
        cell(s.percentiles.median),
        cell(s.percentiles.p90),
        cell(s.percentiles.max)
    );
}

fn time_row(out: &mut String, label: &str, t: &TimePercentiles) {
    if t.solves == 0 {
        let _ = writeln!(out, "  {label:<14} {:>8} solves", 0);
        return;
    }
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

/// The longest failure reason shown in the table (the full text is in `runs.csv`).
const REASON_WIDTH: usize = 110;
/// The most distinct failure reasons listed in the table.
const REASONS_SHOWN: usize = 5;

/// The failed runs, with each reason and how many runs it stopped.
fn failures(out: &mut String, s: &Summary) {
    if s.errors == 0 {
        return;
    }
    let _ = writeln!(
        out,
        "  FAILED: {} of {} runs ({} panics); no statistic below covers them:",
        s.errors, s.runs, s.panics
    );
    for f in s.failures.iter().take(REASONS_SHOWN) {
        let line = f.reason.lines().next().unwrap_or("");
        let mut reason: String = line.chars().take(REASON_WIDTH).collect();
        if reason.len() < f.reason.len() {
            reason.push('…');
        }
        let _ = writeln!(out, "    {:>7} x {reason}", f.runs);
    }
    if s.failures.len() > REASONS_SHOWN {
        let rest: usize = s.failures[REASONS_SHOWN..].iter().map(|f| f.runs).sum();
        let _ = writeln!(
            out,
            "    {rest:>7} x {} other reasons (see the error column of runs.csv)",
            s.failures.len() - REASONS_SHOWN
        );
    }
}

/// The statistics table printed after a Monte Carlo. Failed runs (an error or a panic) are
/// listed with their reasons and counted; every statistic covers the runs that finished.
pub fn format_table(result: &MonteCarloResult) -> String {
    let s = &result.summary;
    let t = &result.timing;
    let mut out = String::new();
    let last = s
        .first_seed
        .saturating_add((s.runs as u64).saturating_sub(1));
    // A merge of shards without wall-clock columns has no timing (0 jobs).
    let timed = t.jobs > 0;
    let how = if timed {
        format!("{} jobs, {:.2} s", t.jobs, t.wall_time_s)
    } else {
        "no timing".to_string()
    };
    let _ = writeln!(
        out,
        "Monte Carlo: scenario {}, estimator {}, seeds {}..={} ({} runs, {how})",
        s.scenario, s.estimator, s.first_seed, last, s.runs
    );
    let _ = writeln!(
        out,
        "  reached the goal: {} of {} ({:.1} %)",
        s.reached_goal,
        s.runs,
        100.0 * s.success_rate
    );
    failures(&mut out, s);
    if s.non_finite_runs > 0 {
        let _ = writeln!(out, "  runs with non-finite numbers: {}", s.non_finite_runs);
    }
    if s.finished == 0 {
        let _ = writeln!(out, "  no run finished, so there are no statistics");
        return out;
    }
    let _ = writeln!(
        out,
        "  {:<28} {:>10} {:>10} {:>10} {:>10}",
        format!("per run ({} finished)", s.finished),
        "mean",
        "median",
        "p90",
        "max"
    );
    for (label, stats) in stat_rows(s) {
        stats_row(&mut out, &label, &stats);
    }
    if timed {
        let _ = writeln!(out, "  solve times over all solves:");
        time_row(&mut out, "MPC", &t.mpc_time);
        time_row(&mut out, &estimator_label(&s.estimator), &t.estimator_time);
    }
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

/// The per-run statistics rows of a summary: the final distances, the RMSE of each state,
/// RMSE / bound and its square (1 on average at the limit) of each state when there is a
/// bound, and the steps.
fn stat_rows(s: &Summary) -> Vec<(String, Stats)> {
    let mut rows = vec![
        (
            "final truth-goal distance".to_string(),
            s.final_truth_distance,
        ),
        (
            "final estimate-goal dist.".to_string(),
            s.final_estimate_distance,
        ),
        (
            "final estimation error".to_string(),
            s.final_estimation_error,
        ),
    ];
    for (name, stats) in s.states.iter().zip(&s.rmse) {
        rows.push((format!("RMSE {name}"), *stats));
    }
    if let Some(bounds) = &s.bound_rmse {
        for (name, stats) in s.states.iter().zip(bounds) {
            rows.push((format!("bound on RMSE {name}"), *stats));
        }
    }
    if let Some(ratios) = &s.rmse_over_bound {
        for (name, stats) in s.states.iter().zip(ratios) {
            rows.push((format!("RMSE / bound {name}"), *stats));
        }
    }
    if let Some(squares) = &s.squared_rmse_over_bound {
        for (name, stats) in s.states.iter().zip(squares) {
            rows.push((format!("(RMSE / bound)^2 {name}"), *stats));
        }
    }
    rows.push(("steps".to_string(), s.steps));
    rows
}

/// The label of an estimator in tables and figures (`MHE`, `EKF`).
pub(super) fn estimator_label(name: &str) -> String {
    name.to_ascii_uppercase()
}

/// The side-by-side table of a comparison: one column group (mean / median) per
/// estimator, then the seed-by-seed wins.
pub fn format_comparison(cmp: &Comparison) -> String {
    let mut out = String::new();
    let Some(first) = cmp.results.first().map(|r| &r.summary) else {
        return out;
    };
    let labels: Vec<String> = cmp
        .results
        .iter()
        .map(|r| estimator_label(&r.summary.estimator))
        .collect();
    let last = first
        .first_seed
        .saturating_add((first.runs as u64).saturating_sub(1));
    let _ = writeln!(
        out,
        "{}: scenario {}, seeds {}..={} ({} runs each)",
        labels.join(" vs "),
        first.scenario,
        first.first_seed,
        last,
        first.runs
    );
    let line = |out: &mut String, label: &str, cells: Vec<String>| {
        let _ = write!(out, "  {label:<28}");
        for c in cells {
            let _ = write!(out, " {c:>21}");
        }
        out.push('\n');
    };
    line(
        &mut out,
        "",
        labels
            .iter()
            .map(|l| format!("{l} mean / median"))
            .collect(),
    );
    let summaries: Vec<&Summary> = cmp.results.iter().map(|r| &r.summary).collect();
    line(
        &mut out,
        "reached the goal",
        summaries
            .iter()
            .map(|s| format!("{:.1} %", 100.0 * s.success_rate))
            .collect(),
    );
    if summaries.iter().any(|s| s.errors > 0) {
        line(
            &mut out,
            "FAILED runs (not in stats)",
            summaries.iter().map(|s| s.errors.to_string()).collect(),
        );
    }
    let cell = |s: &Stats| {
        if s.count > 0 {
            format!("{:>10} {:>10}", num(s.mean), num(s.percentiles.median))
        } else {
            format!("{:>10} {:>10}", "-", "-")
        }
    };
    let rows: Vec<Vec<(String, Stats)>> = summaries.iter().map(|s| stat_rows(s)).collect();
    for (i, (label, _)) in rows[0].iter().enumerate() {
        if label.starts_with("final estimate-goal") {
            continue;
        }
        let cells = rows
            .iter()
            .map(|r| r.get(i).map_or("-".to_string(), |(_, s)| cell(s)))
            .collect();
        line(&mut out, label, cells);
    }
    line(
        &mut out,
        "estimator time p50 / p99",
        cmp.results
            .iter()
            .map(|r| {
                let t = &r.timing.estimator_time;
                format!("{} / {}", time(t.p50), time(t.p99))
            })
            .collect(),
    );
    line(
        &mut out,
        "estimator fallbacks",
        summaries
            .iter()
            .map(|s| s.estimator_fallbacks.to_string())
            .collect(),
    );
    let _ = writeln!(
        out,
        "  seed by seed ({} seeds), strictly best on how many seeds, {}:",
        cmp.seeds_compared,
        labels.join(" / ")
    );
    let wins_row = |out: &mut String, label: &str, f: &dyn Fn(&Wins) -> usize| {
        let counts: Vec<String> = cmp.wins.iter().map(|w| f(w).to_string()).collect();
        let _ = writeln!(out, "    {label:<26} {}", counts.join(" / "));
    };
    wins_row(&mut out, "final truth-goal distance", &|w| {
        w.final_truth_distance
    });
    wins_row(&mut out, "final estimation error", &|w| {
        w.final_estimation_error
    });
    for (i, name) in first.states.iter().enumerate() {
        wins_row(&mut out, &format!("RMSE {name}"), &|w| {
            w.rmse.get(i).copied().unwrap_or(0)
        });
    }
    wins_row(&mut out, "reached the goal (alone)", &|w| {
        w.reached_goal_alone
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> RunMeta {
        RunMeta::of(&recede::scenario::Scenario::builtin("workshop").unwrap())
    }

    fn failed(seed: u64, error: RunError) -> SeedRun {
        SeedRun {
            outcome: RunOutcome::failed(seed, 3, error),
            timing: RunTiming::default(),
        }
    }

    fn finished(seed: u64, distance: f64) -> SeedRun {
        let mut run = failed(seed, RunError::Sim(String::new()));
        run.outcome.error = None;
        run.outcome.summary.steps = 40;
        run.outcome.summary.final_truth_distance = distance;
        run
    }

    fn result(runs: Vec<SeedRun>) -> MonteCarloResult {
        MonteCarloResult::from_runs(meta(), runs, TimingSummary::default())
    }

    #[test]
    fn failed_runs_are_counted_by_reason_and_left_out_of_the_statistics() {
        let too_many = || RunError::Sim("num_path: too many".into());
        let r = result(vec![
            failed(0, too_many()),
            finished(1, 0.25),
            failed(2, too_many()),
            failed(3, RunError::Panic("index out of bounds".into())),
        ]);
        let s = &r.summary;
        assert_eq!((s.runs, s.errors, s.panics, s.finished), (4, 3, 1, 1));
        assert_eq!(s.failures.len(), 2);
        assert_eq!(
            (s.failures[0].reason.as_str(), s.failures[0].runs),
            ("num_path: too many", 2)
        );
        assert_eq!(
            (s.failures[1].reason.as_str(), s.failures[1].runs),
            ("panic: index out of bounds", 1)
        );
        // The failed runs' zeros are in no statistic.
        assert_eq!(s.final_truth_distance.count, 1);
        assert_eq!(s.final_truth_distance.mean, 0.25);
        assert_eq!(s.steps.median(), 40.0);
        let table = format_table(&r);
        assert!(table.contains("FAILED: 3 of 4 runs (1 panics)"), "{table}");
        assert!(table.contains("2 x num_path: too many"), "{table}");
        assert!(table.contains("per run (1 finished)"), "{table}");
        assert!(table.contains("0.2500"), "{table}");
        // The error text reads back as the same typed error.
        for e in [too_many(), RunError::Panic("x".into())] {
            assert_eq!(RunError::from_text(&e.to_string()), e);
        }
    }

    #[test]
    fn when_every_run_fails_there_are_no_statistics_to_misread() {
        let boom = || RunError::Sim("boom".into());
        let r = result(vec![failed(0, boom()), failed(1, boom())]);
        let table = format_table(&r);
        assert!(table.contains("FAILED: 2 of 2 runs"), "{table}");
        assert!(table.contains("no run finished"), "{table}");
        assert!(!table.contains("final truth-goal distance"), "{table}");
        let json: serde_json::Value =
            serde_json::from_str(&summary_json(&r, true).unwrap()).unwrap();
        assert_eq!(json["finished"], 0);
        assert!(json["final_truth_distance"]["mean"].is_null(), "{json}");
        assert_eq!(json["final_truth_distance"]["count"], 0);
        assert_eq!(json["failures"][0]["runs"], 2);
    }
}
