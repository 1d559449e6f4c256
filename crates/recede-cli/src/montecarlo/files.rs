//! The files of a Monte Carlo: `runs.csv`, `summary.json`, the figure, and for a comparison
//! one such folder per estimator plus `comparison.json`.

use super::*;

/// Which columns `runs.csv` has: the reproducible ones, one RMSE per state (and one bound
/// per state when `bound`), the wall-clock ones when `timing`, then the error text.
pub fn csv_columns(states: &[String], bound: bool, timing: bool) -> Vec<String> {
    let mut c: Vec<String> = [
        "seed",
        "reached_goal",
        "steps",
        "final_time",
        "final_estimate_distance",
        "final_truth_distance",
        "final_estimation_error",
    ]
    .map(String::from)
    .to_vec();
    c.extend(states.iter().map(|s| format!("rmse_{s}")));
    if bound {
        c.extend(states.iter().map(|s| format!("bound_rmse_{s}")));
    }
    for solver in ["mpc", "estimator"] {
        for p in ["median", "p90", "max"] {
            c.push(format!("{solver}_iterations_{p}"));
        }
    }
    c.extend(["mpc_fallbacks", "estimator_fallbacks", "non_finite"].map(String::from));
    if timing {
        for solver in ["mpc", "estimator"] {
            for p in ["median", "p90", "max"] {
                c.push(format!("{solver}_time_{p}_s"));
            }
        }
        c.push("wall_time_s".into());
    }
    c.push("error".into());
    c
}

/// Whether any run of `result` has a bound (then `runs.csv` has its columns).
pub fn has_bound(result: &MonteCarloResult) -> bool {
    result.runs.iter().any(|r| r.outcome.bound_rmse.is_some())
}

/// A CSV field: quoted when it holds a comma, a quote or a line break.
pub(super) fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// `runs.csv` as text: the header ([`csv_columns`]), then one row per seed in seed order.
/// Numbers use Rust's shortest round-trip formatting, so the file reads back exactly.
pub fn runs_csv(result: &MonteCarloResult, timing: bool) -> String {
    let bound = has_bound(result);
    let mut out = String::with_capacity(64 + result.runs.len() * 320);
    out.push_str(&csv_columns(&result.meta.states, bound, timing).join(","));
    out.push('\n');
    let nx = result.meta.states.len();
    for r in &result.runs {
        let (o, t) = (&r.outcome, &r.timing);
        let s = &o.summary;
        let p = |p: &Percentiles| format!("{},{},{}", p.median, p.p90, p.max);
        let mut row = vec![
            o.seed.to_string(),
            s.reached_goal.to_string(),
            s.steps.to_string(),
            s.final_time.to_string(),
            s.final_estimate_distance.to_string(),
            s.final_truth_distance.to_string(),
            o.final_estimation_error.to_string(),
        ];
        row.extend((0..nx).map(|i| s.rmse.get(i).copied().unwrap_or(0.0).to_string()));
        if bound {
            row.extend((0..nx).map(|i| {
                o.bound_rmse
                    .as_ref()
                    .and_then(|b| b.get(i))
                    .map_or(String::new(), |v| v.to_string())
            }));
        }
        row.push(p(&s.mpc_iterations));
        row.push(p(&s.estimator_iterations));
        row.push(s.mpc_fallbacks.to_string());
        row.push(s.estimator_fallbacks.to_string());
        row.push(o.non_finite.to_string());
        if timing {
            row.push(p(&t.mpc_time));
            row.push(p(&t.estimator_time));
            row.push(t.wall_time_s.to_string());
        }
        row.push(csv_field(
            &o.error.as_ref().map(|e| e.to_string()).unwrap_or_default(),
        ));
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

#[derive(Serialize)]
struct SummaryFile<'a> {
    #[serde(flatten)]
    summary: &'a Summary,
    #[serde(skip_serializing_if = "Option::is_none")]
    timing: Option<&'a TimingSummary>,
}

/// `summary.json` as text: the [`Summary`] fields, and (when `timing`) the
/// [`TimingSummary`] under `timing`.
pub fn summary_json(result: &MonteCarloResult, timing: bool) -> Result<String, WriteError> {
    let mut text = serde_json::to_string_pretty(&SummaryFile {
        summary: &result.summary,
        timing: timing.then_some(&result.timing),
    })?;
    text.push('\n');
    Ok(text)
}

fn artifact(file_name: impl Into<String>, bytes: Vec<u8>) -> Artifact {
    Artifact {
        file_name: file_name.into(),
        bytes,
    }
}

/// Writes `runs.csv`, `distributions.png`, `distributions.svg` and `summary.json` into
/// `dir` (created if missing), the wall-clock columns included when `timing`, and returns
/// the paths written.
///
/// Everything is rendered in memory first; each file is then written under a temporary
/// name and renamed, `summary.json` last, so a failure leaves no complete-looking output.
pub fn write(
    dir: &Path,
    result: &MonteCarloResult,
    timing: bool,
) -> Result<Vec<PathBuf>, WriteError> {
    let (png, svg) = render_figure(&[result])?;
    let artifacts = [
        artifact(RUNS_FILE, runs_csv(result, timing).into_bytes()),
        artifact(format!("{FIGURE_NAME}.png"), png),
        artifact(format!("{FIGURE_NAME}.svg"), svg.into_bytes()),
        artifact(SUMMARY_FILE, summary_json(result, timing)?.into_bytes()),
    ];
    Ok(write_artifacts(dir, &artifacts)?)
}

#[derive(Serialize)]
struct ComparisonFile<'a> {
    scenario: &'a str,
    first_seed: u64,
    runs: usize,
    estimators: Vec<&'a str>,
    seeds_compared: usize,
    wins: &'a [Wins],
    summaries: Vec<&'a Summary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    timing: Option<Vec<&'a TimingSummary>>,
}

/// `comparison.json` as text: the estimators, the seed-by-seed [`Wins`] and each summary.
pub fn comparison_json(cmp: &Comparison, timing: bool) -> Result<String, WriteError> {
    let first = &cmp.results[0].summary;
    let mut json = serde_json::to_string_pretty(&ComparisonFile {
        scenario: &first.scenario,
        first_seed: first.first_seed,
        runs: first.runs,
        estimators: cmp
            .results
            .iter()
            .map(|r| r.meta.estimator.as_str())
            .collect(),
        seeds_compared: cmp.seeds_compared,
        wins: &cmp.wins,
        summaries: cmp.results.iter().map(|r| &r.summary).collect(),
        timing: timing.then(|| cmp.results.iter().map(|r| &r.timing).collect()),
    })?;
    json.push('\n');
    Ok(json)
}

/// Writes a comparison: each estimator's files ([`write()`]) into `dir/<estimator>`, then
/// `dir/distributions.png` / `.svg` with all of them overlaid and `dir/comparison.json`,
/// last.
pub fn write_comparison(
    dir: &Path,
    cmp: &Comparison,
    timing: bool,
) -> Result<Vec<PathBuf>, WriteError> {
    let results: Vec<&MonteCarloResult> = cmp.results.iter().collect();
    let (png, svg) = render_figure(&results)?;
    let json = comparison_json(cmp, timing)?;
    let mut written = Vec::new();
    for r in &cmp.results {
        written.extend(write(&dir.join(&r.meta.estimator), r, timing)?);
    }
    written.extend(write_artifacts(
        dir,
        &[
            artifact(format!("{FIGURE_NAME}.png"), png),
            artifact(format!("{FIGURE_NAME}.svg"), svg.into_bytes()),
            artifact(COMPARISON_FILE, json.into_bytes()),
        ],
    )?);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("say \"x\"\n"), "\"say \"\"x\"\"\n\"");
    }

    #[test]
    fn the_columns_follow_the_states_the_bound_and_the_timing() {
        let states = ["px", "py", "theta"].map(String::from);
        let plain = csv_columns(&states, false, true).join(",");
        assert!(plain.contains(",rmse_px,rmse_py,rmse_theta,mpc_iterations_median,"));
        assert!(plain.ends_with(",wall_time_s,error"), "{plain}");
        let bound = csv_columns(&states[..1], true, false).join(",");
        assert!(bound.contains(",rmse_px,bound_rmse_px,mpc_"), "{bound}");
        assert!(!bound.contains("_s,"), "{bound}");
    }
}
