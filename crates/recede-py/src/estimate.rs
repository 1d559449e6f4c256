//! `recede.Mhe`: a scenario's estimator, step by step, for a loop written in Python.

use std::sync::Mutex;

use numpy::PyArray1;
use pyo3::prelude::*;
use recede::scenario::{build_estimator, EstimateStep, StepEstimator, StepInputError};
use recede::solver::SolverSettings;

use crate::errors;
use crate::scenario::Scenario;

/// The estimator of a scenario: its MHE, or its EKF when the scenario says
/// `estimator.kind = "ekf"` (`kind` tells which), built exactly as `recede.run` builds it
/// and started the same way, at the scenario's start with the noise-free measurement of
/// it. Each `update(y, u)` takes the measurement `y` after a sample and the control `u`
/// commanded over it, and returns the estimate of the state now.
#[pyclass(module = "recede")]
pub struct Mhe {
    // Python may hand the object to any thread; the estimator is used by one at a time.
    estimator: Mutex<Box<dyn StepEstimator>>,
    last: Option<EstimateStep>,
}

fn input(e: StepInputError) -> PyErr {
    errors::bad_input(e.to_string())
}

impl Mhe {
    fn inner(&mut self) -> &mut dyn StepEstimator {
        self.estimator
            .get_mut()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .as_mut()
    }

    fn shared(&self) -> std::sync::MutexGuard<'_, Box<dyn StepEstimator>> {
        self.estimator
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

#[pymethods]
impl Mhe {
    #[new]
    fn new(scenario: &Scenario) -> PyResult<Self> {
        let estimator = build_estimator(&scenario.loaded.scenario, SolverSettings::default())
            .map_err(|e| errors::RunError::new_err(e.to_string()))?;
        Ok(Self {
            estimator: Mutex::new(estimator),
            last: None,
        })
    }

    /// Estimates the state after the control `u` commanded over the last sample, from the
    /// new measurement `y`; returns the estimate.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        y: Vec<f64>,
        u: Vec<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let step = self.inner().update(&u, &y).map_err(input)?;
        let estimate = PyArray1::from_slice(py, &step.estimate);
        self.last = Some(step);
        Ok(estimate)
    }

    /// Records a sample while the ground truth is known (what the closed loop does for its
    /// first `known_updates` samples under `startup = "seed"`): the measurement `y` after
    /// it, the control `u` commanded over it and the true state `x` after it, which becomes
    /// the estimate.
    fn observe_known(&mut self, y: Vec<f64>, u: Vec<f64>, x: Vec<f64>) -> PyResult<()> {
        self.inner().observe_known(&u, &y, &x).map_err(input)?;
        self.last = None;
        Ok(())
    }

    /// Starts again from the known state `x0` and its measurement `y0` (default: the
    /// noise-free measurement of `x0`).
    #[pyo3(signature = (x0, y0=None))]
    fn start(&mut self, x0: Vec<f64>, y0: Option<Vec<f64>>) -> PyResult<()> {
        let est = self.inner();
        let y0 = match y0 {
            Some(y) => y,
            None => est.measure(&x0).map_err(input)?,
        };
        est.start(&x0, &y0).map_err(input)?;
        self.last = None;
        Ok(())
    }

    /// The noise-free measurement of the state `x` by the scenario's sensors.
    fn measure<'py>(&self, py: Python<'py>, x: Vec<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let y = self.shared().measure(&x).map_err(input)?;
        Ok(PyArray1::from_vec(py, y))
    }

    /// The current estimate.
    #[getter]
    fn estimate<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.shared().estimate())
    }

    /// `"mhe"` or `"ekf"`: the scenario's estimator.
    #[getter]
    fn kind(&self) -> &'static str {
        self.shared().name()
    }

    /// How many samples after the start the closed loop gives the estimator the ground
    /// truth (`observe_known`) instead of an update: the window less one under
    /// `startup = "seed"`, else 0.
    #[getter]
    fn known_updates(&self) -> usize {
        self.shared().known_updates()
    }

    /// How the last update ended (a solver status such as `converged`, or `filtered` for
    /// an EKF), or `None` before the first update.
    #[getter]
    fn status(&self) -> Option<&'static str> {
        self.last.as_ref().map(|s| s.outcome.as_str())
    }

    /// Solver iterations of the last update (0 for an EKF).
    #[getter]
    fn iterations(&self) -> usize {
        self.last.as_ref().map_or(0, |s| s.iterations)
    }

    /// Whether the last estimate is the fallback (the model's prediction) because the
    /// update failed.
    #[getter]
    fn fallback(&self) -> bool {
        self.last.as_ref().is_some_and(|s| s.fallback)
    }

    /// Wall-clock time of the last update, s.
    #[getter]
    fn time_s(&self) -> f64 {
        self.last.as_ref().map_or(0.0, |s| s.time_s)
    }

    fn __repr__(&self) -> String {
        let e = self.shared();
        format!(
            "Mhe(kind={:?}, states={}, outputs={})",
            e.name(),
            e.num_states(),
            e.num_outputs()
        )
    }
}
