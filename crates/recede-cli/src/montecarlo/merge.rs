//! Reading Monte Carlo folders back, and joining the shards of one sweep
//! (`recede montecarlo merge`).

use super::*;

/// A folder read back, or merged: one estimator's Monte Carlo, or a comparison.
#[derive(Debug, Clone, PartialEq)]
pub enum Folder {
    /// `runs.csv` + `summary.json`.
    Single(Box<MonteCarloResult>),
    /// `comparison.json` + one single folder per estimator.
    Comparison(Comparison),
}

/// Why a folder could not be read back or the shards could not be merged (bad input).
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// A file is missing, unreadable or not what recede writes.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The shards do not belong together (names the folders).
    #[error("{0}")]
    Mismatch(String),
}

fn file_error(path: &Path, message: impl Into<String>) -> MergeError {
    MergeError::File {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read(path: &Path) -> Result<String, MergeError> {
    std::fs::read_to_string(path).map_err(|e| file_error(path, e.to_string()))
}

fn json(path: &Path) -> Result<serde_json::Value, MergeError> {
    serde_json::from_str(&read(path)?).map_err(|e| file_error(path, e.to_string()))
}

/// Splits a `runs.csv` line into `n` fields: the last (the error text) may be quoted.
fn split_row(line: &str, n: usize) -> Option<Vec<String>> {
    let mut fields: Vec<String> = line.splitn(n, ',').map(String::from).collect();
    if fields.len() != n {
        return None;
    }
    let last = fields.pop()?;
    let last = match last.strip_prefix('"') {
        Some(quoted) => quoted.strip_suffix('"')?.replace("\"\"", "\""),
        None => last,
    };
    fields.push(last);
    Some(fields)
}

/// Reads one estimator's folder (`runs.csv`, `summary.json`) back.
pub fn read_single(dir: &Path) -> Result<(MonteCarloResult, bool), MergeError> {
    let summary_path = dir.join(SUMMARY_FILE);
    let summary = json(&summary_path)?;
    let text_of = |key: &str| -> Result<String, MergeError> {
        summary[key]
            .as_str()
            .map(String::from)
            .ok_or_else(|| file_error(&summary_path, format!("no text field {key:?}")))
    };
    let states: Vec<String> = summary["states"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|s| s.as_str().map(String::from))
                .collect()
        })
        .ok_or_else(|| file_error(&summary_path, "no list \"states\""))?;
    let meta = RunMeta {
        scenario: text_of("scenario")?,
        scenario_digest: text_of("scenario_digest")?,
        estimator: text_of("estimator")?,
        build: text_of("build")?,
        states,
    };
    let timing_json = summary.get("timing");
    let timing = match timing_json {
        Some(t) => serde_json::from_value::<TimingRead>(t.clone())
            .map_err(|e| file_error(&summary_path, format!("timing: {e}")))?
            .into(),
        None => TimingSummary::default(),
    };
    let csv_path = dir.join(RUNS_FILE);
    let csv = read(&csv_path)?;
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let bound = header.iter().any(|h| h.starts_with("bound_rmse_"));
    let timed = timing_json.is_some();
    let expected = csv_columns(&meta.states, bound, timed);
    if header != expected {
        return Err(file_error(
            &csv_path,
            format!("the header is not {:?}", expected.join(",")),
        ));
    }
    let col = |name: &str| expected.iter().position(|c| c == name).unwrap_or(0);
    let mut runs = Vec::new();
    for (i, line) in lines.enumerate() {
        let row = split_row(line, expected.len())
            .and_then(|f| parse_row(&f, &meta.states, bound, timed, &col))
            .ok_or_else(|| file_error(&csv_path, format!("row {} cannot be read", i + 1)))?;
        runs.push(row);
    }
    let first_seed = summary["first_seed"].as_u64();
    let consecutive = runs
        .iter()
        .zip(first_seed.unwrap_or(0)..)
        .all(|(r, s)| r.outcome.seed == s);
    if runs.is_empty() || !consecutive || first_seed != runs.first().map(|r| r.outcome.seed) {
        return Err(file_error(
            &csv_path,
            "the seeds are not first_seed, first_seed + 1, ... of summary.json",
        ));
    }
    Ok((MonteCarloResult::from_runs(meta, runs, timing), timed))
}

fn parse_row(
    f: &[String],
    states: &[String],
    bound: bool,
    timed: bool,
    col: &dyn Fn(&str) -> usize,
) -> Option<SeedRun> {
    let num = |name: &str| f[col(name)].parse::<f64>().ok();
    let int = |name: &str| f[col(name)].parse::<usize>().ok();
    let pct = |prefix: &str, suffix: &str| -> Option<Percentiles> {
        Some(Percentiles {
            median: num(&format!("{prefix}_median{suffix}"))?,
            p90: num(&format!("{prefix}_p90{suffix}"))?,
            max: num(&format!("{prefix}_max{suffix}"))?,
        })
    };
    let rmse: Option<Vec<f64>> = states.iter().map(|s| num(&format!("rmse_{s}"))).collect();
    let bound_rmse = if bound && !f[col(&format!("bound_rmse_{}", states.first()?))].is_empty() {
        Some(
            states
                .iter()
                .map(|s| num(&format!("bound_rmse_{s}")))
                .collect::<Option<Vec<f64>>>()?,
        )
    } else {
        None
    };
    let error = &f[col("error")];
    let summary = RunSummary {
        steps: int("steps")?,
        reached_goal: f[col("reached_goal")].parse().ok()?,
        final_time: num("final_time")?,
        final_estimate_distance: num("final_estimate_distance")?,
        final_truth_distance: num("final_truth_distance")?,
        rmse: rmse?,
        mpc_time: Percentiles::default(),
        estimator_time: Percentiles::default(),
        mpc_iterations: pct("mpc_iterations", "")?,
        estimator_iterations: pct("estimator_iterations", "")?,
        mpc_fallbacks: int("mpc_fallbacks")?,
        estimator_fallbacks: int("estimator_fallbacks")?,
    };
    let timing = if timed {
        RunTiming {
            mpc_time: pct("mpc_time", "_s")?,
            estimator_time: pct("estimator_time", "_s")?,
            wall_time_s: num("wall_time_s")?,
        }
    } else {
        RunTiming::default()
    };
    Some(SeedRun {
        outcome: RunOutcome {
            seed: f[col("seed")].parse().ok()?,
            summary,
            final_estimation_error: num("final_estimation_error")?,
            non_finite: int("non_finite")?,
            bound_rmse,
            error: (!error.is_empty()).then(|| RunError::from_text(error)),
        },
        timing,
    })
}

/// The `timing` object of `summary.json`, read back.
#[derive(serde::Deserialize)]
struct TimingRead {
    jobs: usize,
    wall_time_s: f64,
    mpc_time: PercentilesRead,
    estimator_time: PercentilesRead,
}

#[derive(serde::Deserialize)]
struct PercentilesRead {
    solves: usize,
    mean: f64,
    p50: f64,
    p90: f64,
    p99: f64,
    max: f64,
}

impl From<PercentilesRead> for TimePercentiles {
    fn from(p: PercentilesRead) -> Self {
        Self {
            solves: p.solves,
            mean: p.mean,
            p50: p.p50,
            p90: p.p90,
            p99: p.p99,
            max: p.max,
        }
    }
}

impl From<TimingRead> for TimingSummary {
    fn from(t: TimingRead) -> Self {
        Self {
            jobs: t.jobs,
            wall_time_s: t.wall_time_s,
            mpc_time: t.mpc_time.into(),
            estimator_time: t.estimator_time.into(),
        }
    }
}

/// The estimators of a comparison folder (from its `comparison.json`), or `None` for a
/// single folder.
fn comparison_estimators(dir: &Path) -> Result<Option<Vec<String>>, MergeError> {
    let path = dir.join(COMPARISON_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let value = json(&path)?;
    let names = value["estimators"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|s| s.as_str().map(String::from))
                .collect()
        })
        .ok_or_else(|| file_error(&path, "no list \"estimators\""))?;
    Ok(Some(names))
}

/// Reads the shard folders `dirs` and merges them into the result of one run over all
/// their seeds; the second value says whether every shard had its wall-clock columns.
pub fn merge_folders(dirs: &[PathBuf]) -> Result<(Folder, bool), MergeError> {
    let name = |d: &PathBuf| d.display().to_string();
    let kinds: Vec<Option<Vec<String>>> = dirs
        .iter()
        .map(|d| comparison_estimators(d))
        .collect::<Result<_, _>>()?;
    for (d, k) in dirs.iter().zip(&kinds).skip(1) {
        if *k != kinds[0] {
            return Err(MergeError::Mismatch(format!(
                "{} and {} are not shards of one sweep: {} and {}",
                name(&dirs[0]),
                name(d),
                describe_kind(&kinds[0]),
                describe_kind(k)
            )));
        }
    }
    let merge_one = |sub: Option<&str>| -> Result<(MonteCarloResult, bool), MergeError> {
        let mut shards = Vec::new();
        let mut timed = true;
        for d in dirs {
            let dir = sub.map_or(d.clone(), |s| d.join(s));
            let (r, t) = read_single(&dir)?;
            timed &= t;
            shards.push((name(d), r));
        }
        let merged = MonteCarloResult::merge(shards).map_err(|e| match e {
            MonteCarloError::Mismatch(m) => MergeError::Mismatch(m),
            other => MergeError::Mismatch(other.to_string()),
        })?;
        Ok((merged, timed))
    };
    match &kinds[0] {
        None => {
            let (r, timed) = merge_one(None)?;
            Ok((Folder::Single(Box::new(r)), timed))
        }
        Some(estimators) => {
            let mut results = Vec::new();
            let mut timed = true;
            for e in estimators {
                let (r, t) = merge_one(Some(e))?;
                timed &= t;
                results.push(r);
            }
            Ok((Folder::Comparison(Comparison::of(results)), timed))
        }
    }
}

fn describe_kind(k: &Option<Vec<String>>) -> String {
    match k {
        None => "one estimator's folder".into(),
        Some(e) => format!("a comparison of {}", e.join(",")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_split_with_a_quoted_error_text() {
        assert_eq!(
            split_row("1,2,\"a, \"\"b\"\"\"", 3).unwrap(),
            ["1", "2", "a, \"b\""]
        );
        assert_eq!(split_row("1,2,", 3).unwrap(), ["1", "2", ""]);
        assert!(split_row("1,2", 3).is_none());
    }
}
