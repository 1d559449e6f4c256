//! The MHE estimator: an [`EstimationOcp`] over a sliding window, and a [`Solver`].
//!
//! Feed it the first measurement, then after every control step the commanded control and
//! the new measurement ([`Mhe::push`]); [`Mhe::solve`] returns the estimate of the current
//! state. The window grows to its length and then slides. With a prior
//! ([`Mhe::set_prior`]) the first state carries an arrival cost whose mean is carried
//! forward (the previous solution's estimate of the new first state) as the window slides.
//! A solve that does not converge falls back to the model prediction from the last estimate.

use crate::model::{Discretized, Dynamics, Measurement};
use crate::ocp::{EstimationOcp, ProblemDataError};
use crate::solver::{SettingsError, SolveInfo, Solver, SolverSettings};
use std::collections::VecDeque;

/// The outcome of one estimator solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MheStep<const NX: usize> {
    /// The estimate of the current state (the last state of the window).
    pub estimate: [f64; NX],
    /// The solve.
    pub info: SolveInfo,
    /// Whether `estimate` is the model prediction instead of this solve's result.
    pub fallback: bool,
}

/// A moving-horizon estimator.
#[derive(Debug, Clone)]
pub struct Mhe<M, H, const NX: usize, const NU: usize> {
    problem: EstimationOcp<M, H, NX, NU>,
    solver: Solver<NX, NU>,
    window: usize,
    /// The window's measurements, `NY` per stage, flat.
    measurements: VecDeque<f64>,
    /// Their informative flags, same layout.
    masks: VecDeque<bool>,
    /// One measurement's flags (scratch, allocated once).
    flags: Vec<bool>,
    controls: VecDeque<[f64; NU]>,
    /// Stages dropped from the front since the last solve.
    dropped: usize,
    estimate: [f64; NX],
    solved: bool,
}

impl<M, H, const NX: usize, const NU: usize> Mhe<M, H, NX, NU>
where
    M: Dynamics<NX, NU>,
    H: Measurement<NX>,
{
    /// An estimator with a window of `window` controls (`window + 1` measurements) over
    /// `problem` (model, sensor, weights and bounds; its window data is managed here),
    /// starting from the estimate `initial_estimate`.
    pub fn new(
        problem: EstimationOcp<M, H, NX, NU>,
        window: usize,
        initial_estimate: [f64; NX],
        settings: SolverSettings,
    ) -> Result<Self, SettingsError> {
        let solver = Solver::new(window.max(1), 0, settings)?;
        let ny = problem.outputs();
        Ok(Self {
            problem,
            solver,
            window,
            measurements: VecDeque::with_capacity((window + 2) * ny),
            masks: VecDeque::with_capacity((window + 2) * ny),
            flags: vec![true; ny],
            controls: VecDeque::with_capacity(window + 1),
            dropped: 0,
            estimate: initial_estimate,
            solved: false,
        })
    }

    /// Enables the arrival cost `|x_0 - mean|_P^2` with diagonal weight `weight`.
    pub fn set_prior(&mut self, mean: [f64; NX], weight: [f64; NX]) {
        self.problem.arrival = Some((mean, weight));
    }

    /// The problem, with the current window.
    pub fn problem(&self) -> &EstimationOcp<M, H, NX, NU> {
        &self.problem
    }

    /// The discretised model.
    pub fn model(&self) -> &Discretized<M> {
        &self.problem.model
    }

    /// The last estimate.
    pub fn estimate(&self) -> [f64; NX] {
        self.estimate
    }

    /// Overrides the current estimate (used while the ground truth is assumed known).
    pub fn set_estimate(&mut self, x: [f64; NX]) {
        self.estimate = x;
    }

    /// Controls in the window.
    pub fn window_len(&self) -> usize {
        self.controls.len()
    }

    /// Whether the window holds its full length.
    pub fn is_full(&self) -> bool {
        self.controls.len() >= self.window
    }

    /// Adds the first measurement (before any control), `NY` outputs.
    pub fn push_first(&mut self, y: &[f64]) -> Result<(), ProblemDataError> {
        self.check(y)?;
        self.measurements.clear();
        self.masks.clear();
        self.controls.clear();
        self.append(y);
        Ok(())
    }

    /// Adds the control commanded over the last step and the measurement taken after it
    /// (`NY` outputs), dropping the oldest stage once the window is full.
    pub fn push(&mut self, control: [f64; NU], y: &[f64]) -> Result<(), ProblemDataError> {
        self.check(y)?;
        self.controls.push_back(control);
        self.append(y);
        if self.controls.len() > self.window {
            let ny = self.problem.outputs();
            self.controls.pop_front();
            self.measurements.drain(..ny);
            self.masks.drain(..ny);
            self.dropped += 1;
        }
        Ok(())
    }

    fn check(&self, y: &[f64]) -> Result<(), ProblemDataError> {
        let ny = self.problem.outputs();
        if y.len() == ny {
            Ok(())
        } else {
            Err(ProblemDataError::Length {
                name: "measurement",
                expected: ny,
                got: y.len(),
            })
        }
    }

    fn append(&mut self, y: &[f64]) {
        self.problem.sensor().informative(y, &mut self.flags);
        self.measurements.extend(y);
        self.masks.extend(&self.flags);
    }

    /// Estimates the current state from the window. `guess` (one state per measurement)
    /// replaces the warm start; without it, the previous solution is shifted and extended
    /// by the model, or on the first solve the model is rolled out from the estimate.
    pub fn solve(&mut self, guess: Option<&[[f64; NX]]>) -> MheStep<NX> {
        let n = self.controls.len();
        if self.solved && self.dropped > 0 {
            // Carry the arrival cost forward: its new mean is the previous solution's
            // estimate of the state that now opens the window.
            if let Some((_, weight)) = self.problem.arrival {
                let k = self.dropped.min(self.solver.iterate().horizon());
                self.problem.arrival = Some((self.solver.iterate().state(k), weight));
            }
        }
        self.problem
            .set_window(
                self.measurements.make_contiguous(),
                self.masks.make_contiguous(),
                self.controls.make_contiguous(),
            )
            .expect("the window is kept consistent by push");
        let newest = self.controls.back().copied().unwrap_or([0.0; NU]);
        let model = &self.problem.model;
        let prediction = if n > 0 {
            model.step(&self.estimate, &newest)
        } else {
            self.estimate
        };
        let warm = self.solved && guess.is_none() && self.dropped <= 1;
        let it = self.solver.iterate_mut();
        if warm {
            if self.dropped == 1 {
                it.shift(Some(newest));
            } else {
                it.set_horizon(n);
            }
            if n >= 1 {
                // The new last stage: the model's prediction from the previous last state.
                let x_prev = it.state(n - 1);
                it.set_control(n - 1, newest);
                it.set_state(n, model.step(&x_prev, &newest));
            }
        } else {
            it.set_horizon(n);
            match (guess, self.problem.arrival) {
                (Some(g), _) => {
                    for (k, x) in g.iter().take(n + 1).enumerate() {
                        it.set_state(k, *x);
                    }
                }
                (None, Some((mean, _))) => {
                    // Roll the model forward from the prior with the commanded controls.
                    let mut x = mean;
                    it.set_state(0, x);
                    for (k, u) in self.controls.iter().enumerate() {
                        x = model.step(&x, u);
                        it.set_state(k + 1, x);
                    }
                }
                (None, None) => {
                    for k in 0..=n {
                        it.set_state(k, self.estimate);
                    }
                }
            }
            for (k, u) in self.controls.iter().enumerate() {
                it.set_control(k, *u);
            }
            it.forget_duals();
        }
        self.dropped = 0;
        let info = self.solver.solve(&self.problem);
        if info.status.is_usable() {
            self.estimate = self.solver.iterate().state(n);
            self.solved = true;
            MheStep {
                estimate: self.estimate,
                info,
                fallback: false,
            }
        } else {
            self.estimate = prediction;
            self.solved = false;
            MheStep {
                estimate: prediction,
                info,
                fallback: true,
            }
        }
    }

    /// The states of the last solution, one per measurement in the window.
    pub fn trajectory(&self) -> Vec<[f64; NX]> {
        self.solver.iterate().states().collect()
    }
}
