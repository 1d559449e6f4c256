//! The files of a Monte Carlo: `runs.csv`, `summary.json`, the figure.

use super::*;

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("say \"x\"\n"), "\"say \"\"x\"\"\n\"");
    }
}
