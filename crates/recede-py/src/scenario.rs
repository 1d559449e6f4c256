//! `recede.Scenario`: a checked scenario and the exact text it came from.

use pyo3::prelude::*;
use recede::sim::RecordNames;
use recede_cli::cli::error::CliError;
use recede_cli::cli::source::{self, LoadedScenario};

use crate::errors;

/// A scenario: model, sensors, MPC, estimator, noise and stop rule, checked as
/// `recede scenario check` checks a file.
#[pyclass(module = "recede", frozen)]
pub struct Scenario {
    pub(crate) loaded: LoadedScenario,
    pub(crate) names: RecordNames,
}

#[pymethods]
impl Scenario {
    /// A built-in scenario by name (`Scenario.names()` lists them).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        if !recede::scenario::builtin_names().contains(&name) {
            let e = recede::scenario::ScenarioError::UnknownPreset { name: name.into() };
            return Err(errors::bad_input(e.to_string()));
        }
        Self::checked(source::load(name))
    }

    /// The scenario in the TOML file at `path`.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        let text = path.to_string_lossy();
        // `source::load` takes a bare name as a built-in; a path is always a file here.
        let arg = if path.components().count() == 1 && !text.ends_with(".toml") {
            format!("./{text}")
        } else {
            text.into_owned()
        };
        Self::checked(source::load(&arg))
    }

    /// The scenario written in the TOML `text`.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Self::checked(source::load_text(text))
    }

    /// The names of the built-in scenarios.
    #[staticmethod]
    fn names() -> Vec<&'static str> {
        recede::scenario::builtin_names().to_vec()
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        &self.loaded.scenario.name
    }

    /// The control period in seconds.
    #[getter]
    fn dt(&self) -> f64 {
        self.loaded.scenario.dt
    }

    /// The model's state names.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.names.states.clone()
    }

    /// The model's control names.
    #[getter]
    fn control_names(&self) -> Vec<String> {
        self.names.controls.clone()
    }

    /// The sensors' output names.
    #[getter]
    fn output_names(&self) -> Vec<String> {
        self.names.outputs.clone()
    }

    /// The TOML text the scenario was read from.
    fn to_toml(&self) -> &str {
        &self.loaded.text
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, {})",
            self.loaded.scenario.name, self.loaded.origin
        )
    }
}

impl Scenario {
    /// A loaded scenario, with its loop built once as `recede scenario check` does, so that
    /// every error `recede run` would report is raised here.
    fn checked(loaded: Result<LoadedScenario, CliError>) -> PyResult<Self> {
        let loaded = loaded.map_err(errors::from_cli)?;
        let names = recede::scenario::build(&loaded.scenario, &Default::default())
            .map_err(|e| errors::from_cli(recede_cli::cli::run::build_error(e)))?
            .names();
        Ok(Self { loaded, names })
    }
}
