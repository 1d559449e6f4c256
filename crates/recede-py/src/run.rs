//! `recede.run` and `recede.Run`: one closed-loop run as numpy arrays, and its run folder.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use recede::sim::{RunRecord, StepRecord};
use recede_cli::cli::output::{NoiseOrigin, Timing};
use recede_cli::cli::run::{self as run_cmd, default_folder};
use recede_cli::cli::run_folder::Destination;
use recede_cli::cli::source::LoadedScenario;

use crate::errors;
use crate::scenario::Scenario;

/// A finished closed-loop run: one row per control step in every array.
#[pyclass(module = "recede", frozen)]
pub struct Run {
    loaded: LoadedScenario,
    origin: NoiseOrigin,
    record: RunRecord,
    loop_s: f64,
}

/// Rows of `steps` picked by `field`, as a `(steps, width)` float array.
fn matrix<'py>(
    py: Python<'py>,
    steps: &[StepRecord],
    width: usize,
    field: impl Fn(&StepRecord) -> &[f64],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = steps
        .iter()
        .flat_map(|s| field(s).iter().copied())
        .collect();
    PyArray1::from_vec(py, flat).reshape([steps.len(), width])
}

#[pymethods]
impl Run {
    /// Time of each step, s.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.record.steps.iter().map(|s| s.t))
    }

    /// Ground-truth states, `(steps, states)`.
    #[getter]
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.record.steps, self.nx(), |s| &s.truth)
    }

    /// The states the controller used (the estimator's output), `(steps, states)`.
    #[getter]
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.record.steps, self.nx(), |s| &s.estimate)
    }

    /// The reference states, `(steps, states)`.
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.record.steps, self.nx(), |s| &s.reference)
    }

    /// The measurements the estimator received, `(steps, outputs)`.
    #[getter]
    fn measurements<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.record.steps, self.ny(), |s| &s.measurement)
    }

    /// The noise-free measurements of the ground truth, `(steps, outputs)`.
    #[getter]
    fn measurements_clean<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.record.steps, self.ny(), |s| &s.measurement_clean)
    }

    /// The controls the MPC commanded, `(steps, controls)`.
    #[getter]
    fn controls<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.record.steps, self.nu(), |s| &s.control_commanded)
    }

    /// The controls the robot received (commanded plus actuator noise), `(steps, controls)`.
    #[getter]
    fn controls_applied<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, &self.record.steps, self.nu(), |s| &s.control_applied)
    }

    /// The model's state names (the columns of `truth` and `estimate`).
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.record.names.states.clone()
    }

    /// The model's control names (the columns of `controls`).
    #[getter]
    fn control_names(&self) -> Vec<String> {
        self.record.names.controls.clone()
    }

    /// The sensors' output names (the columns of `measurements`).
    #[getter]
    fn output_names(&self) -> Vec<String> {
        self.record.names.outputs.clone()
    }

    /// The estimator that ran (`mhe`, `ekf`).
    #[getter]
    fn estimator(&self) -> &str {
        &self.record.names.estimator
    }

    /// The run's summary (the `summary` object of the run folder's summary.json).
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let json = serde_json::to_string(&self.record.summary)
            .map_err(|e| errors::RunError::new_err(e.to_string()))?;
        let value = py.import("json")?.call_method1("loads", (json,))?;
        Ok(value.cast_into::<PyDict>()?)
    }

    /// The noise drawn at every step as the run folder's noise.csv text (replay it with
    /// `recede.run(scenario, noise=path)`).
    fn noise_csv(&self) -> String {
        recede::noise::to_csv_string(&self.record.noise_channels, &self.record.noise)
    }

    /// Writes the run folder `folder` (default `runs/<scenario>-seed<N>`) exactly as
    /// `recede run` does; `force` replaces only a folder recede wrote, `plots=False` leaves
    /// the figures out, `timing=False` the wall-clock times. Returns the folder.
    #[pyo3(signature = (folder=None, force=false, plots=true, timing=true))]
    fn save(
        &self,
        folder: Option<PathBuf>,
        force: bool,
        plots: bool,
        timing: bool,
    ) -> PyResult<String> {
        let out =
            folder.unwrap_or_else(|| default_folder(&self.loaded.scenario.name, &self.origin));
        let destination = Destination::check(&out, force).map_err(errors::from_cli)?;
        let timing = timing.then_some(Timing {
            loop_s: self.loop_s,
        });
        let written = run_cmd::write_folder(
            &destination,
            &self.loaded,
            &self.origin,
            &self.record,
            timing,
            plots,
        )
        .map_err(errors::from_cli)?;
        Ok(written.display().to_string())
    }

    fn __len__(&self) -> usize {
        self.record.steps.len()
    }

    fn __repr__(&self) -> String {
        let s = &self.record.summary;
        format!(
            "Run({:?}, steps={}, reached_goal={})",
            self.loaded.scenario.name, s.steps, s.reached_goal
        )
    }
}

impl Run {
    fn nx(&self) -> usize {
        self.record.names.states.len()
    }
    fn nu(&self) -> usize {
        self.record.names.controls.len()
    }
    fn ny(&self) -> usize {
        self.record.names.outputs.len()
    }
}

/// Runs the closed loop of `scenario` with the noise of `seed`, or replays the noise file
/// `noise` (a run folder's noise.csv). The same scenario and seed give the same run, bit
/// for bit, as `recede run`.
#[pyfunction]
#[pyo3(signature = (scenario, seed=0, noise=None))]
pub fn run(
    py: Python<'_>,
    scenario: &Scenario,
    seed: u64,
    noise: Option<PathBuf>,
) -> PyResult<Run> {
    let loaded = scenario.loaded.clone();
    py.detach(move || {
        let prepared = run_cmd::prepare(&loaded, Some(seed), noise.as_deref(), false)?;
        let origin = prepared.origin.clone();
        let (record, loop_s) = prepared.run()?;
        Ok(Run {
            loaded,
            origin,
            record,
            loop_s,
        })
    })
    .map_err(errors::from_cli)
}
