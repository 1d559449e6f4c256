//! Monte Carlo files and tables: the runner and its statistics are
//! [`recede::montecarlo`] (re-exported here); this module writes `runs.csv` (one row per
//! seed), `distributions.png` / `.svg` (histograms of the per-run results) and
//! `summary.json` into a folder, each through a temporary name, `summary.json` last
//! ([`write()`]); prints the terminal table ([`format_table`]); does the same for a
//! comparison of estimators ([`write_comparison`], [`format_comparison`]); and reads shard
//! folders back and joins them ([`merge_folders`]), byte-identical to one run over the same
//! seeds when the wall-clock columns are left out (`timing = false`).
//!
//! ```no_run
//! use recede::scenario::Scenario;
//! use recede_cli::montecarlo;
//!
//! let scenario = Scenario::builtin("seed").unwrap();
//! let result = montecarlo::run(&scenario, 0..100, 2, |_done| {}).unwrap();
//! print!("{}", montecarlo::format_table(&result));
//! montecarlo::write(std::path::Path::new("runs/mc"), &result, true).unwrap();
//! ```

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use recede::sim::record::{Percentiles, RunSummary};
use serde::Serialize;

pub use recede::montecarlo::*;

use crate::report::{palette, write_artifacts, Artifact, ReportError};

mod figure;
mod files;
mod merge;
mod table;

pub use figure::{render_figure, FIGURE_SIZE};
pub use files::{
    comparison_json, csv_columns, has_bound, runs_csv, summary_json, write, write_comparison,
};
pub use merge::{merge_folders, read_single, Folder, MergeError};
use table::estimator_label;
pub use table::{format_comparison, format_table};

/// File name of the per-seed table.
pub const RUNS_FILE: &str = "runs.csv";
/// File name of the summary.
pub const SUMMARY_FILE: &str = "summary.json";
/// File stem of the distributions figure (`.png` and `.svg`).
pub const FIGURE_NAME: &str = "distributions";
/// File name of the comparison summary written by [`write_comparison`].
pub const COMPARISON_FILE: &str = "comparison.json";

/// Why the files of a Monte Carlo could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// Serialising a summary failed.
    #[error("summary.json: {0}")]
    Json(#[from] serde_json::Error),
    /// Drawing or writing the files failed.
    #[error("{0}")]
    Report(#[from] ReportError),
}

/// Estimators named in a comma-separated list (`mhe,ekf`), for `--compare`.
pub fn parse_estimators(list: &str) -> Result<Vec<recede::scenario::EstimatorKind>, String> {
    let kinds = list
        .split(',')
        .map(parse_estimator)
        .collect::<Result<Vec<_>, _>>()?;
    check_estimators(&kinds).map_err(|e| e.to_string())?;
    Ok(kinds)
}

#[cfg(test)]
mod tests {
    use super::*;
    use recede::scenario::EstimatorKind;

    #[test]
    fn estimator_names_round_trip() {
        for kind in [EstimatorKind::Mhe, EstimatorKind::Ekf] {
            assert_eq!(parse_estimator(estimator_name(kind)), Ok(kind));
        }
        assert_eq!(parse_estimator(" EKF "), Ok(EstimatorKind::Ekf));
        assert!(parse_estimator("ukf").unwrap_err().contains("\"ukf\""));
        assert_eq!(
            parse_estimators("ekf, mhe"),
            Ok(vec![EstimatorKind::Ekf, EstimatorKind::Mhe])
        );
        assert!(parse_estimators("mhe,mhe")
            .unwrap_err()
            .contains("mhe is listed twice"));
    }
}
