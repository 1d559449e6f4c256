//! The terminal tables of a Monte Carlo and of a comparison.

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
        cell(s.median),
        cell(s.p95),
        cell(s.max)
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
        "p95",
        "max"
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

pub(super) fn estimator_label(name: &str) -> &'static str {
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
    let last = m
        .first_seed
        .saturating_add((m.runs as u64).saturating_sub(1));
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
    let cell = |s: &Stats, v: f64| if s.count > 0 { num(v) } else { "-".to_string() };
    let row = |out: &mut String, label: &str, a: &Stats, b: &Stats| {
        let _ = writeln!(
            out,
            "  {label:<28} {:>10} {:>10} {:>10} {:>10}",
            cell(a, a.mean),
            cell(a, a.median),
            cell(b, b.mean),
            cell(b, b.median)
        );
    };
    let _ = writeln!(
        out,
        "  {:<28} {:>21} {:>21}",
        "reached the goal",
        format!("{:.1} %", 100.0 * m.success_rate),
        format!("{:.1} %", 100.0 * e.success_rate)
    );
    if m.errors + e.errors > 0 {
        let _ = writeln!(
            out,
            "  {:<28} {:>21} {:>21}",
            "FAILED runs (not in stats)", m.errors, e.errors
        );
    }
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
