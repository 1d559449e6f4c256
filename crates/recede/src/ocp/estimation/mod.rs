//! The MHE problem: the state trajectory that best explains a window of measurements and
//! commanded controls.
//!
//! ```text
//! min  |x_0 - xbar|^2_P                                  (arrival cost, optional)
//!    + sum_{k<=M} sum_i rho_i( V_i mask_ki (y_ki - h_i(x_k))^2 )
//!    + sum_{k<M}  |v_k - c_k|^2_W                        (process noise)
//! s.t. x_{k+1} = F(x_k, u_k)        actuator form:  u_k = v_k, c_k = um_k (commanded)
//!      x_{k+1} = F(x_k, um_k) + v_k additive form:  c_k = 0
//!      box bounds on every x_k and v_k
//! ```
//!
//! # The weight convention (one for the whole crate)
//!
//! `|r|^2_W = r' W r`, **without a factor 1/2**, for every term above: the arrival cost, the
//! measurement terms and the process-noise terms alike. With `W` the inverse covariance of
//! each residual the objective is therefore twice the negative log posterior (up to a
//! constant), and its minimiser is the maximum a posteriori estimate; the factor 2 is common
//! to every term and changes nothing. The MPC's tracking cost ([`super::TrackingOcp`]) uses
//! the same convention.
//!
//! A scenario file builds the diagonal weights from noise standard deviations `s` with its
//! estimator's `weighting`:
//!
//! - `"inverse_std"` (the seed's default): `W = inv(sqrt(cov))`, a weight `1 / s` per
//!   channel. Not statistically consistent, but the seed's pinned numbers depend on it.
//! - `"inverse_covariance"`: `W = inv(cov)`, a weight `1 / s^2`: the maximum a posteriori
//!   estimate under Gaussian noise, and what the propagated arrival cost assumes.
//!
//! The propagated arrival cost ([`crate::mhe::ArrivalCost::Filtering`]) reads every weight
//! as an inverse covariance (`R = V^-1`, `Q = W^-1`), so that the prior it carries forward
//! is consistent with the stage costs whatever the weighting.
//!
//! # Forms
//!
//! The decision input `v_k` has its own dimension `NV`: `NV = NU` for the actuator form
//! (process noise added to the commanded controls, the seed's, built by
//! [`MheProblem::new`]) and `NV = NX` for additive process noise on the state (built by
//! [`MheProblem::new_additive`], weight `W = Q^-1` dense or diagonal). Const generics cannot
//! express `NU + NX`, so the two forms are separate problems rather than one with both.
//!
//! A window of zero controls (the first measurement alone) is solved as a horizon-1
//! problem whose second state is pinned to the first by the dynamics `x_1 = x_0` (and a
//! dummy input held at zero): the prior plus one measurement, with no solver change.
//! Angle outputs are wrapped; a masked output (see [`Measurement::informative`]) contributes
//! nothing. Each sensor channel carries a [`Loss`]: quadratic (the seed's) or pseudo-Huber.

mod arrival;
mod cost;
mod loss;
mod ocp_impl;

pub use arrival::{filtering_step, spd_inverse, Arrival};
pub use loss::Loss;

use super::{weighted_sq, Bounds, CostDerivatives, Ocp, StageHessian};
use crate::model::{angle_outputs, Discretized, Measurement, StepModel};
use nalgebra::SMatrix;

/// Sensors with at most this many outputs are evaluated in a buffer on the stack.
const INLINE_OUTPUTS: usize = 8;

/// Problem data that does not fit the problem's dimensions.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemDataError {
    /// A vector has the wrong number of entries.
    #[error("{name}: expected {expected} entries, got {got}")]
    Length {
        /// Which data.
        name: &'static str,
        /// The entries it must have.
        expected: usize,
        /// The entries it has.
        got: usize,
    },
    /// A weight or loss parameter is out of range.
    #[error("{name}[{index}]: {reason}, got {value}")]
    Invalid {
        /// Which data.
        name: &'static str,
        /// The entry.
        index: usize,
        /// The rejected value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A stage index beyond the horizon.
    #[error("stage {stage} is beyond the horizon N = {horizon}")]
    Stage {
        /// The stage asked for.
        stage: usize,
        /// The horizon.
        horizon: usize,
    },
}

fn check_len(name: &'static str, expected: usize, got: usize) -> Result<(), ProblemDataError> {
    if expected == got {
        Ok(())
    } else {
        Err(ProblemDataError::Length {
            name,
            expected,
            got,
        })
    }
}

/// How the process noise enters the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoiseForm {
    /// Through the controls: `x+ = F(x, v)`, `v` near the commanded control (`NV = NU`).
    Actuator,
    /// Added to the state: `x+ = F(x, um) + v`, `v` near zero (`NV = NX`).
    Additive,
}

/// The MHE problem over any discrete model `F` ([`StepModel`]) and sensor `H`, with `NX`
/// states, `NU` controls and `NV` process-noise inputs (`NV = NU`: actuator form, the
/// default; `NV = NX`: additive form). See the module docs for the cost and the weight
/// convention.
///
/// The sensor's number of outputs `NY` is known at run time; the window's measurements
/// and masks are stored flat (`NY` per stage) and updated in place.
#[derive(Debug, Clone)]
pub struct MheProblem<F, H, const NX: usize, const NU: usize, const NV: usize = NU> {
    /// The discrete model.
    pub model: F,
    sensor: H,
    form: NoiseForm,
    /// Measurements `y_0..y_M`, `NY` each, flat.
    measurements: Vec<f64>,
    /// Which outputs of each measurement count, `NY` each, flat.
    masks: Vec<bool>,
    /// Commanded controls `um_0..um_{M-1}` (`M` entries).
    controls: Vec<[f64; NU]>,
    /// Diagonal of the measurement weight V (`NY` entries).
    measurement_weight: Vec<f64>,
    /// The loss of each sensor channel.
    losses: Vec<Loss>,
    /// The process-noise weight W (diagonal in the seed).
    input_weight: SMatrix<f64, NV, NV>,
    input_diagonal: bool,
    /// The seed's arrival cost: prior mean `xbar` and the diagonal of its weight P.
    pub arrival: Option<([f64; NX], [f64; NX])>,
    /// A dense arrival cost (added to [`MheProblem::arrival`] when both are set).
    pub arrival_dense: Option<Arrival<NX>>,
    /// Bounds on every state.
    pub state_bounds: Bounds<NX>,
    /// Bounds on every process-noise input `v_k` (the controls, in the actuator form).
    pub control_bounds: Bounds<NV>,
    ny: usize,
    state_angles: [bool; NX],
    output_angles: Vec<bool>,
}

/// The seed's MHE problem: continuous dynamics `M` discretised, process noise through the
/// controls.
pub type EstimationOcp<M, H, const NX: usize, const NU: usize> =
    MheProblem<Discretized<M>, H, NX, NU, NU>;

impl<F, H, const NX: usize, const NU: usize> MheProblem<F, H, NX, NU, NU>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    /// An estimation problem with process noise through the controls, weight
    /// `diag(control_weight)`, over an empty window; fill it with
    /// [`MheProblem::set_window`]. `measurement_weight` has one entry per sensor output.
    pub fn new(
        model: F,
        sensor: H,
        measurement_weight: &[f64],
        control_weight: [f64; NU],
    ) -> Result<Self, ProblemDataError> {
        let w = SMatrix::from_diagonal(&control_weight.into());
        Self::build(model, sensor, measurement_weight, NoiseForm::Actuator, w)
    }
}

impl<F, H, const NX: usize, const NU: usize> MheProblem<F, H, NX, NU, NX>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    /// An estimation problem with additive process noise `x+ = F(x, um) + w`, weight
    /// `process_weight = Q^-1` (symmetric positive semidefinite, dense or diagonal).
    pub fn new_additive(
        model: F,
        sensor: H,
        measurement_weight: &[f64],
        process_weight: SMatrix<f64, NX, NX>,
    ) -> Result<Self, ProblemDataError> {
        Self::build(
            model,
            sensor,
            measurement_weight,
            NoiseForm::Additive,
            process_weight,
        )
    }
}

impl<F, H, const NX: usize, const NU: usize, const NV: usize> MheProblem<F, H, NX, NU, NV>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    fn build(
        model: F,
        sensor: H,
        measurement_weight: &[f64],
        form: NoiseForm,
        input_weight: SMatrix<f64, NV, NV>,
    ) -> Result<Self, ProblemDataError> {
        let ny = sensor.outputs();
        check_len("measurement_weight", ny, measurement_weight.len())?;
        let state_angles = model.angle_states();
        let output_angles = angle_outputs(&sensor);
        let mut problem = Self {
            model,
            sensor,
            form,
            measurements: Vec::new(),
            masks: Vec::new(),
            controls: Vec::new(),
            measurement_weight: measurement_weight.to_vec(),
            losses: vec![Loss::Quadratic; ny],
            input_weight: SMatrix::zeros(),
            input_diagonal: true,
            arrival: None,
            arrival_dense: None,
            state_bounds: Bounds::free(),
            control_bounds: Bounds::free(),
            ny,
            state_angles,
            output_angles,
        };
        problem.set_input_weight(input_weight)?;
        Ok(problem)
    }

    /// How the process noise enters.
    pub fn noise_form(&self) -> NoiseForm {
        self.form
    }

    /// The process-noise weight W (`NV x NV`).
    pub fn input_weight(&self) -> &SMatrix<f64, NV, NV> {
        &self.input_weight
    }

    /// Replaces the process-noise weight W (finite and symmetric).
    pub fn set_input_weight(&mut self, w: SMatrix<f64, NV, NV>) -> Result<(), ProblemDataError> {
        for (index, &value) in w.iter().enumerate() {
            if !value.is_finite() {
                return Err(ProblemDataError::Invalid {
                    name: "process_weight",
                    index,
                    value,
                    reason: "must be finite",
                });
            }
        }
        if (w - w.transpose()).amax() > 1e-12 * w.amax().max(1.0) {
            return Err(ProblemDataError::Invalid {
                name: "process_weight",
                index: 0,
                value: f64::NAN,
                reason: "must be symmetric",
            });
        }
        self.input_diagonal = (0..NV).all(|i| (0..NV).all(|j| i == j || w[(i, j)] == 0.0));
        self.input_weight = w;
        Ok(())
    }

    /// The diagonal of the seed's control weight (the actuator form's W).
    pub fn control_weight(&self) -> [f64; NV] {
        std::array::from_fn(|i| self.input_weight[(i, i)])
    }

    /// The sensor model.
    pub fn sensor(&self) -> &H {
        &self.sensor
    }

    /// The number of sensor outputs `NY`.
    pub fn outputs(&self) -> usize {
        self.ny
    }

    /// The diagonal of the measurement weight V.
    pub fn measurement_weight(&self) -> &[f64] {
        &self.measurement_weight
    }

    /// Replaces the diagonal of the measurement weight V (one entry per output).
    pub fn set_measurement_weight(&mut self, weight: &[f64]) -> Result<(), ProblemDataError> {
        check_len("measurement_weight", self.ny, weight.len())?;
        self.measurement_weight.copy_from_slice(weight);
        Ok(())
    }

    /// The loss of each sensor channel.
    pub fn losses(&self) -> &[Loss] {
        &self.losses
    }

    /// Sets the loss of each sensor channel (one per output; pseudo-Huber thresholds
    /// finite and positive).
    pub fn set_losses(&mut self, losses: &[Loss]) -> Result<(), ProblemDataError> {
        check_len("losses", self.ny, losses.len())?;
        for (index, l) in losses.iter().enumerate() {
            if !l.is_valid() {
                let value = match l {
                    Loss::PseudoHuber { delta } => *delta,
                    Loss::Quadratic => f64::NAN,
                };
                return Err(ProblemDataError::Invalid {
                    name: "huber_delta",
                    index,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        self.losses.copy_from_slice(losses);
        Ok(())
    }

    /// The measurement of window stage `k`.
    pub fn measurement(&self, k: usize) -> &[f64] {
        &self.measurements[k * self.ny..(k + 1) * self.ny]
    }

    /// Which outputs of the measurement of window stage `k` count.
    pub fn mask(&self, k: usize) -> &[bool] {
        &self.masks[k * self.ny..(k + 1) * self.ny]
    }

    /// The number of measurements in the window (`M + 1`, or 0 before the first
    /// [`MheProblem::set_window`]).
    pub fn measurement_count(&self) -> usize {
        match self.measurements.len().checked_div(self.ny) {
            Some(count) => count,
            // A sensor without outputs: the window is as long as its controls say.
            None if self.measurements.is_empty() && self.controls.is_empty() => 0,
            None => self.controls.len() + 1,
        }
    }

    /// The commanded controls of the window.
    pub fn controls(&self) -> &[[f64; NU]] {
        &self.controls
    }

    /// Whether the window is the first measurement alone (solved as a horizon-1 problem
    /// with `x_1 = x_0`).
    pub fn is_single_measurement(&self) -> bool {
        self.controls.is_empty() && self.measurement_count() == 1
    }

    /// The decision input the model's own prediction implies at stage `k`: the commanded
    /// control (actuator form) or zero (additive form, and the single-measurement stage).
    pub fn nominal_input(&self, k: usize) -> [f64; NV] {
        match (self.form, self.controls.get(k)) {
            (NoiseForm::Actuator, Some(u)) => std::array::from_fn(|i| u[i]),
            _ => [0.0; NV],
        }
    }

    /// Replaces the window: `controls.len() + 1` measurements of `NY` outputs each, flat,
    /// with their masks (same layout). Reuses the existing storage.
    pub fn set_window(
        &mut self,
        measurements: &[f64],
        masks: &[bool],
        controls: &[[f64; NU]],
    ) -> Result<(), ProblemDataError> {
        let expected = (controls.len() + 1) * self.ny;
        check_len("measurements", expected, measurements.len())?;
        check_len("masks", expected, masks.len())?;
        self.measurements.clear();
        self.measurements.extend_from_slice(measurements);
        self.masks.clear();
        self.masks.extend_from_slice(masks);
        self.controls.clear();
        self.controls.extend_from_slice(controls);
        Ok(())
    }
}
