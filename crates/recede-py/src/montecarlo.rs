//! `recede.montecarlo`: many seeds of a scenario in parallel, by the library's runner.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use recede::montecarlo as mc;
use recede_cli::cli::error::CliError;

use crate::errors;
use crate::scenario::Scenario;

/// Runs `runs` seeds of `scenario` from `first_seed` on `jobs` threads (default: one per
/// core) and returns `{"summary": ..., "runs": [...]}`: the statistics that
/// `recede montecarlo` writes to summary.json, and one outcome per seed, in seed order. A
/// run that fails is an outcome with its error, not an exception.
#[pyfunction]
#[pyo3(signature = (scenario, runs, jobs=None, first_seed=0))]
pub fn montecarlo<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    runs: u64,
    jobs: Option<usize>,
    first_seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    if runs == 0 {
        return Err(errors::bad_input("runs: must be at least 1, got 0"));
    }
    let seeds = mc::checked_seeds(first_seed, runs).ok_or_else(|| {
        errors::bad_input(format!(
            "first_seed: {first_seed} with runs = {runs} goes past the largest seed {}",
            u64::MAX
        ))
    })?;
    let s = scenario.loaded.scenario.clone();
    let result = py
        .detach(move || mc::run(&s, seeds, jobs.unwrap_or(0), |_| {}))
        .map_err(|e| errors::from_cli(CliError::bad_input(e.to_string())))?;
    let outcomes: Vec<_> = result.outcomes();
    let json = serde_json::json!({ "summary": result.summary, "runs": outcomes });
    let value = py
        .import("json")?
        .call_method1("loads", (json.to_string(),))?;
    Ok(value.cast_into::<PyDict>()?)
}
