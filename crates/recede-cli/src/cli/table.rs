//! The summary table `recede run` prints.

use std::fmt::Write as _;

use recede::sim::record::{Percentiles, RunSummary};

/// What the table says about the run besides the [`RunSummary`].
#[derive(Debug, Clone)]
pub struct TableContext<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Where it came from (`built-in seed`, a path).
    pub origin: String,
    /// How the noise was made (`seed 0`, `replay of FILE`).
    pub noise: String,
    /// Sample time, s.
    pub dt: f64,
    /// The goal tolerance on the estimate's distance.
    pub goal_tolerance: f64,
    /// Wall-clock time of the closed loop, s.
    pub loop_s: f64,
    /// The estimator that ran, as labelled (`MHE`, `EKF`).
    pub estimator: String,
    /// The model's state names (the RMSE row).
    pub states: Vec<String>,
}

/// The table, ending in a newline.
pub fn summary_table(ctx: &TableContext<'_>, s: &RunSummary) -> String {
    let mut out = String::new();
    let row = |out: &mut String, label: &str, value: String| {
        let _ = writeln!(out, "  {label:<16} {value}");
    };
    let _ = writeln!(
        out,
        "recede run: {} ({}), {}",
        ctx.scenario, ctx.origin, ctx.noise
    );
    row(
        &mut out,
        "steps",
        format!(
            "{} ({} s simulated, dt {} s; loop {:.1} ms wall-clock)",
            s.steps,
            fmt_g(s.final_time),
            ctx.dt,
            ctx.loop_s * 1e3
        ),
    );
    row(
        &mut out,
        "goal",
        if s.reached_goal {
            format!(
                "reached at t = {} s (estimate within {})",
                fmt_g(s.final_time),
                ctx.goal_tolerance
            )
        } else {
            format!(
                "not reached (estimate still {} away, tolerance {})",
                sig(s.final_estimate_distance),
                ctx.goal_tolerance
            )
        },
    );
    row(
        &mut out,
        "final distance",
        format!(
            "estimate {}   ground truth {}",
            sig(s.final_estimate_distance),
            sig(s.final_truth_distance)
        ),
    );
    row(
        &mut out,
        "estimation RMSE",
        s.rmse
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let name = ctx.states.get(i).map_or("?", String::as_str);
                match recede_cli::report::units::unit_of(name) {
                    Some(u) => format!("{name} {} {u}", sig(*v)),
                    None => format!("{name} {}", sig(*v)),
                }
            })
            .collect::<Vec<_>>()
            .join("   "),
    );
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "  {:<6} {:>10} {:>10} {:>10}   {:>22}   {:>9}",
        "solve", "median µs", "p90 µs", "max µs", "iterations med/p90/max", "fallbacks"
    );
    let solve_row = |out: &mut String, name: &str, t: &Percentiles, it: &Percentiles, fb| {
        let _ = writeln!(
            out,
            "  {:<6} {:>10.1} {:>10.1} {:>10.1}   {:>22}   {:>9}",
            name,
            t.median * 1e6,
            t.p90 * 1e6,
            t.max * 1e6,
            format!("{} / {} / {}", it.median, it.p90, it.max),
            fb
        );
    };
    solve_row(
        &mut out,
        "MPC",
        &s.mpc_time,
        &s.mpc_iterations,
        s.mpc_fallbacks,
    );
    if s.estimator_iterations.max > 0.0 || s.estimator_time.max > 0.0 {
        solve_row(
            &mut out,
            &ctx.estimator,
            &s.estimator_time,
            &s.estimator_iterations,
            s.estimator_fallbacks,
        );
    } else {
        let _ = writeln!(
            out,
            "  {:<6} (no estimator solve in this run)",
            ctx.estimator
        );
    }
    out
}

/// A number with 3 significant digits, in plain or scientific notation by size.
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e4).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

/// A time like `10.4`: at most 3 decimals, trailing zeros dropped.
fn fmt_g(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(0.0), "0");
        assert_eq!(sig(0.004986), "0.00499");
        assert_eq!(sig(0.01714), "0.0171");
        assert_eq!(sig(1.5), "1.50");
        assert_eq!(sig(123.4), "123");
        assert_eq!(sig(1.2e-5), "1.20e-5");
        assert_eq!(fmt_g(10.4), "10.4");
        assert_eq!(fmt_g(10.0), "10");
    }

    #[test]
    fn the_table_names_the_estimator_and_the_states_that_ran() {
        let ctx = TableContext {
            scenario: "pendulum",
            origin: "built-in pendulum".into(),
            noise: "seed 0".into(),
            dt: 0.05,
            goal_tolerance: 0.1,
            loop_s: 0.2,
            estimator: "EKF".into(),
            states: vec!["phi".into(), "omega".into()],
        };
        let p = Percentiles {
            median: 1e-5,
            p90: 2e-5,
            max: 3e-5,
        };
        let summary = RunSummary {
            steps: 10,
            reached_goal: true,
            final_time: 0.5,
            final_estimate_distance: 0.01,
            final_truth_distance: 0.02,
            rmse: vec![0.1, 0.2],
            mpc_time: p,
            estimator_time: p,
            mpc_iterations: p,
            estimator_iterations: p,
            mpc_fallbacks: 0,
            estimator_fallbacks: 0,
        };
        let text = summary_table(&ctx, &summary);
        assert!(text.contains("phi 0.100 rad   omega 0.200 rad/s"), "{text}");
        assert!(text.contains("  EKF "), "{text}");
        assert!(!text.contains("MHE"), "{text}");
    }
}
