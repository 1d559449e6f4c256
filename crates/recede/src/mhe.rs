//! The MHE estimator: an [`EstimationOcp`](crate::ocp::EstimationOcp) over a sliding
//! window, and a [`Solver`].
//!
//! Feed it the first measurement, then after every control step the commanded control and
//! the new measurement ([`Mhe::push`]); [`Mhe::solve`] returns the estimate of the current
//! state. The window grows to its length and then slides. With a prior
//! ([`Mhe::set_prior`]) the first state carries an arrival cost whose mean is carried
//! forward (the previous solution's estimate of the new first state) as the window slides.
//! A solve that does not converge falls back to the model prediction from the last estimate.
//!
//! The arrival cost is an [`ArrivalCost`]: none, the seed's fixed diagonal weight (its mean
//! carried forward), or a prior whose covariance is propagated at every slide by the EKF
//! recursion along the MHE's own solution ([`ArrivalCost::Filtering`], the "filtering"
//! update of Rao, Rawlings & Mayne 2003; with the prior's mean by the EKF step,
//! [`ArrivalCost::Kalman`]; or their "smoothing" update, [`ArrivalCost::Smoothing`]). The
//! estimator is usable from the first
//! measurement on: a window of zero controls is the prior plus that measurement.

use crate::model::{Discretized, Measurement, StepModel};
use crate::ocp::{filtering_step, spd_inverse, Arrival, MheProblem, ProblemDataError};
use crate::solver::{SettingsError, SolveInfo, Solver, SolverSettings};
use nalgebra::{SMatrix, SVector};
use std::collections::VecDeque;

/// The seed's MHE: the unicycle seen by the range-bearing sensor at the origin.
pub type SeedMhe = Mhe<crate::model::Unicycle, crate::model::RangeBearing, 3, 2>;

/// The arrival cost of the window's first state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ArrivalCost<const NX: usize> {
    /// No prior: the first state is free.
    None,
    /// The seed's: a fixed diagonal weight `|x_0 - mean|^2_diag(weight)`; as the window
    /// slides the mean becomes the previous solution's estimate of the new first state and
    /// the weight stays.
    Fixed {
        /// The initial mean.
        mean: [f64; NX],
        /// The diagonal of the weight.
        weight: [f64; NX],
    },
    /// A dense prior `|x_0 - mean|^2_{P^-1}` with `P` propagated at every slide by the EKF
    /// covariance recursion linearised at the MHE's own solution
    /// ([`crate::ocp::filtering_step`]): the measurement of the state leaving the window is
    /// absorbed, and the result predicted through the model with the process noise. The
    /// mean is the previous solution's estimate of the new first state, as in the seed.
    /// Weights are read as inverse covariances (see the weight convention in
    /// [`crate::ocp::MheProblem`]). That mean already holds the window's measurements, which
    /// the stage costs count again: the prior is overconfident, which helps a poor start
    /// converge fast (the reactor example) but costs accuracy in steady state under
    /// inverse-covariance weights; [`ArrivalCost::Kalman`] is the consistent choice.
    Filtering {
        /// The initial mean.
        mean: [f64; NX],
        /// The initial covariance `P0` (symmetric positive definite).
        covariance: SMatrix<f64, NX, NX>,
    },
    /// As [`ArrivalCost::Filtering`], but the mean follows the same EKF step as the
    /// covariance (the prior updated with the leaving measurement, linearised at the
    /// solution, then predicted with the nominal input): the strict filtering prior, with
    /// which the MHE of a linear system without active bounds is the Kalman filter.
    Kalman {
        /// The initial mean.
        mean: [f64; NX],
        /// The initial covariance `P0` (symmetric positive definite).
        covariance: SMatrix<f64, NX, NX>,
    },
    /// The "smoothing" update of Rao, Rawlings & Mayne (2003): the prior on the new first
    /// state `x_k` is the previous window's smoothed estimate of it with its smoothed
    /// covariance `Pi`, minus the measurements counted twice (those of `x_k .. x_n`, which
    /// the new window's stage costs hold again). Linearised at the previous solution, the
    /// correction is the information `(Lambda, eta)` those measurements (and the process
    /// noise between them) carry about `x_k`, found by a backward information filter; by
    /// the two-filter identity `Pi^-1 - Lambda` is the forward-propagated `P^-1` of
    /// [`ArrivalCost::Filtering`], and the prior's mean is the smoothed estimate moved by
    /// `-P eta`. The covariance is propagated as in [`ArrivalCost::Filtering`]; on a linear
    /// system without active bounds the MHE with it is the Kalman filter.
    Smoothing {
        /// The initial mean.
        mean: [f64; NX],
        /// The initial covariance `P0` (symmetric positive definite).
        covariance: SMatrix<f64, NX, NX>,
    },
}

/// How a propagated arrival prior's mean moves as the window slides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MeanUpdate {
    /// The previous solution's estimate of the new first state ([`ArrivalCost::Filtering`]).
    Solution,
    /// The EKF step of the prior ([`ArrivalCost::Kalman`]).
    Kalman,
    /// The smoothed estimate less the measurements counted twice
    /// ([`ArrivalCost::Smoothing`]).
    Smoothing,
}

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

/// A moving-horizon estimator over any discrete model `F`, with `NV` process-noise inputs
/// (`NV = NU`: through the controls; `NV = NX`: additive, see [`MheProblem`]).
#[derive(Debug, Clone)]
pub struct MovingHorizon<F, H, const NX: usize, const NU: usize, const NV: usize = NU> {
    problem: MheProblem<F, H, NX, NU, NV>,
    solver: Solver<NX, NV>,
    /// The propagated arrival covariance `P` (the [`ArrivalCost::Filtering`] mode).
    covariance: Option<SMatrix<f64, NX, NX>>,
    /// How the propagated prior's mean moves.
    mean_update: MeanUpdate,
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

/// The seed's MHE: continuous dynamics discretised, process noise through the controls.
pub type Mhe<M, H, const NX: usize, const NU: usize> = MovingHorizon<Discretized<M>, H, NX, NU, NU>;

impl<F, H, const NX: usize, const NU: usize, const NV: usize> MovingHorizon<F, H, NX, NU, NV>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    /// An estimator with a window of `window` controls (`window + 1` measurements) over
    /// `problem` (model, sensor, weights and bounds; its window data is managed here),
    /// starting from the estimate `initial_estimate`.
    pub fn new(
        problem: MheProblem<F, H, NX, NU, NV>,
        window: usize,
        initial_estimate: [f64; NX],
        settings: SolverSettings,
    ) -> Result<Self, SettingsError> {
        let solver = Solver::new(window.max(1), 0, settings)?;
        let ny = problem.outputs();
        Ok(Self {
            problem,
            solver,
            covariance: None,
            mean_update: MeanUpdate::Solution,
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

    /// Enables the seed's arrival cost `|x_0 - mean|_P^2` with diagonal weight `weight`
    /// (the same as [`ArrivalCost::Fixed`]).
    pub fn set_prior(&mut self, mean: [f64; NX], weight: [f64; NX]) {
        self.problem.arrival = Some((mean, weight));
        self.problem.arrival_dense = None;
        self.covariance = None;
    }

    /// Sets the arrival cost; a [`ArrivalCost::Filtering`] covariance that is not symmetric
    /// positive definite is refused (the setting is left unchanged).
    pub fn set_arrival_cost(&mut self, arrival: ArrivalCost<NX>) -> Result<(), ProblemDataError> {
        match arrival {
            ArrivalCost::None => {
                self.problem.arrival = None;
                self.problem.arrival_dense = None;
                self.covariance = None;
            }
            ArrivalCost::Fixed { mean, weight } => self.set_prior(mean, weight),
            ArrivalCost::Filtering { mean, covariance }
            | ArrivalCost::Kalman { mean, covariance }
            | ArrivalCost::Smoothing { mean, covariance } => {
                let a = Arrival::from_covariance(mean, &covariance).ok_or(
                    ProblemDataError::Invalid {
                        name: "prior_covariance",
                        index: 0,
                        value: f64::NAN,
                        reason: "must be symmetric positive definite",
                    },
                )?;
                self.problem.arrival = None;
                self.problem.arrival_dense = Some(a);
                self.covariance = Some((covariance + covariance.transpose()) * 0.5);
                self.mean_update = match arrival {
                    ArrivalCost::Kalman { .. } => MeanUpdate::Kalman,
                    ArrivalCost::Smoothing { .. } => MeanUpdate::Smoothing,
                    _ => MeanUpdate::Solution,
                };
            }
        }
        Ok(())
    }

    /// The arrival covariance `P` now in force (the [`ArrivalCost::Filtering`] mode).
    pub fn arrival_covariance(&self) -> Option<&SMatrix<f64, NX, NX>> {
        self.covariance.as_ref()
    }

    /// The problem, with the current window.
    pub fn problem(&self) -> &MheProblem<F, H, NX, NU, NV> {
        &self.problem
    }

    /// The discrete model.
    pub fn model(&self) -> &F {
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

    /// Carries the arrival cost forward over the `dropped` stages that left the window,
    /// along the previous solution (still in the solver, with the previous window still in
    /// the problem). After a failed solve the seed's fixed prior stays as it was, and a
    /// propagated prior takes the EKF step linearised at its own mean instead.
    fn slide_arrival(&mut self, solved: bool) {
        let k = self.dropped.min(self.problem.controls().len());
        if k == 0 {
            return;
        }
        if solved {
            let mean = self.solver.iterate().state(k);
            if let Some((_, weight)) = self.problem.arrival {
                self.problem.arrival = Some((mean, weight));
            }
        }
        let (Some(dense), Some(mut covariance)) = (self.problem.arrival_dense, self.covariance)
        else {
            return;
        };
        let mut weight = dense.weight;
        let mut mean = dense.mean;
        for j in 0..k {
            let (x, v) = if solved {
                let it = self.solver.iterate();
                (it.state(j), it.control(j))
            } else {
                (mean, self.problem.nominal_input(j))
            };
            match self.filtering_step(j, &x, &v, &mean, &weight) {
                Some((m, p, w)) => {
                    mean = m;
                    covariance = p;
                    weight = w;
                }
                // A singular step keeps the last weight: the prior stays usable.
                None => break,
            }
        }
        if solved {
            match self.mean_update {
                MeanUpdate::Solution => mean = self.solver.iterate().state(k),
                MeanUpdate::Kalman => {}
                MeanUpdate::Smoothing => {
                    mean = self
                        .smoothing_mean(k, &covariance)
                        .unwrap_or_else(|| self.solver.iterate().state(k));
                }
            }
        }
        self.covariance = Some(covariance);
        self.problem.arrival_dense = Some(Arrival { mean, weight });
    }

    /// One EKF step of the arrival prior `(mean, weight = P^-1)` over window stage `j`,
    /// linearised at the solution `(x, v)`: the measurement `y_j` absorbed (a Gauss-Newton
    /// step from `x` on the prior plus that measurement), then the posterior mean predicted
    /// with the nominal input and the covariance by `A P+ A' + Qx`. Returns the new mean,
    /// covariance and weight.
    fn filtering_step(
        &self,
        j: usize,
        x: &[f64; NX],
        v: &[f64; NV],
        mean: &[f64; NX],
        weight: &SMatrix<f64, NX, NX>,
    ) -> Option<([f64; NX], SMatrix<f64, NX, NX>, SMatrix<f64, NX, NX>)> {
        let p = &self.problem;
        let (info, b) = p.measurement_linearization(j, x);
        let posterior = spd_inverse(&(weight + info))?;
        let d = nalgebra::SVector::from(p.state_difference(mean, x));
        let dx = posterior * (weight * d + b);
        let x_post: [f64; NX] = std::array::from_fn(|i| x[i] + dx[i]);
        let next_mean = p.predict(j, &x_post, &p.nominal_input(j));
        let (a, q) = p.transition_covariance(j, x, v);
        let cov = filtering_step(weight, &info, &a, &q)?;
        let w = spd_inverse(&cov)?;
        next_mean
            .iter()
            .all(|v| v.is_finite())
            .then_some((next_mean, cov, w))
    }

    /// The smoothing update's prior mean for the new first state `x_k` (the previous
    /// window, of `n` controls, still in the problem and its solution in the solver):
    /// `x_k - P eta`, with `x_k` the smoothed estimate, `P` the propagated covariance and
    /// `eta` the information vector that the measurements of stages `k..=n` and the process
    /// noise between them carry about `x_k`, by a backward information filter in deviations
    /// from the solution. `None` when a step is singular.
    fn smoothing_mean(&self, k: usize, covariance: &SMatrix<f64, NX, NX>) -> Option<[f64; NX]> {
        let p = &self.problem;
        let it = self.solver.iterate();
        let n = p.controls().len();
        let (mut lambda, mut eta) = p.measurement_linearization(n, &it.state(n));
        for j in (k..n).rev() {
            let x = it.state(j);
            let (a, qx) = p.transition_covariance(j, &x, &it.control(j));
            // The prior mean of the deviation of x_{j+1}: the nominal input's prediction
            // less the solution's next state (G (nominal - v), to first order).
            let nominal = p.predict(j, &x, &p.nominal_input(j));
            let c = SVector::from(p.state_difference(&nominal, &it.state(j + 1)));
            // The likelihood convolved with the process noise: (I + Lambda Qx)^-1 (Lambda, eta).
            let s_inv = (SMatrix::<f64, NX, NX>::identity() + lambda * qx).try_inverse()?;
            let lt = s_inv * lambda;
            let et = s_inv * eta;
            let lt = (lt + lt.transpose()) * 0.5;
            lambda = a.transpose() * lt * a;
            eta = a.transpose() * (et - lt * c);
            let (info, b) = p.measurement_linearization(j, &x);
            lambda += info;
            eta += b;
        }
        let dx = covariance * eta;
        let xk = it.state(k);
        let mean: [f64; NX] = std::array::from_fn(|i| xk[i] - dx[i]);
        mean.iter().all(|v| v.is_finite()).then_some(mean)
    }

    /// The mean of the arrival cost in force, if any.
    fn arrival_mean(&self) -> Option<[f64; NX]> {
        match (&self.problem.arrival_dense, &self.problem.arrival) {
            (Some(a), _) => Some(a.mean),
            (None, Some((mean, _))) => Some(*mean),
            (None, None) => None,
        }
    }

    /// Estimates the current state from the window. `guess` (one state per measurement)
    /// replaces the warm start; without it, the previous solution is shifted and extended
    /// by the model, or on the first solve the model is rolled out from the prior mean (or
    /// the estimate). A window of the first measurement alone is solved too (the prior
    /// plus that measurement).
    pub fn solve(&mut self, guess: Option<&[[f64; NX]]>) -> MheStep<NX> {
        let n = self.controls.len();
        if self.dropped > 0 {
            self.slide_arrival(self.solved);
        }
        self.problem
            .set_window(
                self.measurements.make_contiguous(),
                self.masks.make_contiguous(),
                self.controls.make_contiguous(),
            )
            .expect("the window is kept consistent by push");
        let horizon = crate::ocp::Ocp::horizon(&self.problem);
        let problem = &self.problem;
        let newest = if n > 0 {
            problem.nominal_input(n - 1)
        } else {
            [0.0; NV]
        };
        let prediction = if n > 0 {
            problem.predict(n - 1, &self.estimate, &newest)
        } else {
            self.estimate
        };
        let warm = self.solved && guess.is_none() && self.dropped <= 1;
        let arrival_mean = self.arrival_mean();
        let it = self.solver.iterate_mut();
        if warm {
            if self.dropped == 1 {
                it.shift(Some(newest));
            } else {
                it.set_horizon(horizon);
            }
            if n >= 1 {
                // The new last stage: the model's prediction from the previous last state.
                let x_prev = it.state(n - 1);
                it.set_control(n - 1, newest);
                it.set_state(n, problem.predict(n - 1, &x_prev, &newest));
            }
        } else {
            it.set_horizon(horizon);
            match (guess, arrival_mean) {
                (Some(g), _) => {
                    for (k, x) in g.iter().take(n + 1).enumerate() {
                        it.set_state(k, *x);
                    }
                }
                (None, Some(mean)) => {
                    // Roll the model forward from the prior with the nominal inputs.
                    let mut x = mean;
                    it.set_state(0, x);
                    for k in 0..n {
                        x = problem.predict(k, &x, &problem.nominal_input(k));
                        it.set_state(k + 1, x);
                    }
                }
                (None, None) => {
                    for k in 0..=n {
                        it.set_state(k, self.estimate);
                    }
                }
            }
            for k in 0..horizon {
                it.set_control(k, problem.nominal_input(k));
            }
            it.forget_duals();
        }
        if n == 0 {
            // The single-measurement window: its second state is a pinned copy.
            let x0 = it.state(0);
            it.set_state(1, x0);
            it.set_control(0, [0.0; NV]);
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
        let count = self.problem.measurement_count().max(1);
        self.solver.iterate().states().take(count).collect()
    }
}
