//! `recede.Mpc`: a scenario's MPC, step by step, for a loop written in Python.

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use std::sync::Mutex;

use pyo3::prelude::*;
use recede::scenario::{build_planner, Plan, Planner};
use recede::solver::SolverSettings;

use crate::errors;
use crate::scenario::Scenario;

/// The MPC of a scenario (its model, horizon, weights, bounds, obstacles and reference),
/// built exactly as `recede.run` builds it. Each `step(x, t)` plans from the state `x` at
/// time `t` (stage `k` tracks the scenario's reference at `t + k dt`), warm-started from
/// the previous plan shifted by one step, and returns the control to apply now; a failed
/// solve falls back to the previous plan (`fallback` says so).
#[pyclass(module = "recede")]
pub struct Mpc {
    // Python may hand the object to any thread; the planner is used by one at a time.
    planner: Mutex<Box<dyn Planner>>,
    nx: usize,
    nu: usize,
    last: Option<Plan>,
}

#[pymethods]
impl Mpc {
    #[new]
    fn new(scenario: &Scenario) -> PyResult<Self> {
        let planner = build_planner(&scenario.loaded.scenario, SolverSettings::default())
            .map_err(|e| errors::RunError::new_err(e.to_string()))?;
        Ok(Self {
            planner: Mutex::new(planner),
            nx: scenario.names.states.len(),
            nu: scenario.names.controls.len(),
            last: None,
        })
    }

    /// Plans from the state `x` at time `t` (s) and returns the control to apply now.
    #[pyo3(signature = (x, t=0.0))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x: Vec<f64>,
        t: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if !t.is_finite() {
            return Err(errors::bad_input(format!("t: must be finite, got {t}")));
        }
        if x.len() != self.nx {
            return Err(errors::bad_input(format!(
                "x: expected {} states, got {}",
                self.nx,
                x.len()
            )));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(errors::bad_input(format!(
                "x[{i}]: must be finite, got {}",
                x[i]
            )));
        }
        let plan = self
            .planner
            .get_mut()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .plan_at(&x, t);
        let control = PyArray1::from_slice(py, &plan.control);
        self.last = Some(plan);
        Ok(control)
    }

    /// The states planned by the last step, `(N + 1, states)`.
    #[getter]
    fn predicted_states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = self.last.as_ref().map_or(&[][..], |p| &p.states[..]);
        rows_array(py, rows, self.nx)
    }

    /// The controls planned by the last step, `(N, controls)`.
    #[getter]
    fn planned_controls<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows = self.last.as_ref().map_or(&[][..], |p| &p.controls[..]);
        rows_array(py, rows, self.nu)
    }

    /// How the last solve ended (`converged`, `acceptable`, `max_iterations`, ...), or
    /// `None` before the first step.
    #[getter]
    fn status(&self) -> Option<&'static str> {
        self.last.as_ref().map(|p| p.info.status.as_str())
    }

    /// Interior-point iterations of the last solve.
    #[getter]
    fn iterations(&self) -> usize {
        self.last.as_ref().map_or(0, |p| p.info.iterations)
    }

    /// Whether the last control is the fallback (the previous plan) instead of the solve's.
    #[getter]
    fn fallback(&self) -> bool {
        self.last.as_ref().is_some_and(|p| p.fallback)
    }
}

fn rows_array<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    width: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    PyArray1::from_vec(py, flat).reshape([rows.len(), width])
}
