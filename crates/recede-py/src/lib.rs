//! The `recede` Python module (`recede._recede`): a thin layer over the Rust crates.
//!
//! Scenarios are loaded, checked and run by exactly the code the `recede` binary uses
//! (`recede_cli::cli`), so files, limits and messages are the same; this layer only turns
//! records into numpy arrays and errors into Python exceptions.

mod control;
mod errors;
mod estimate;
mod montecarlo;
mod run;
mod scenario;

use pyo3::prelude::*;

#[pymodule]
fn _recede(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<errors::ScenarioError>())?;
    m.add("RunError", m.py().get_type::<errors::RunError>())?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<run::Run>()?;
    m.add_class::<control::Mpc>()?;
    m.add_class::<estimate::Mhe>()?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(montecarlo::montecarlo, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
