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
mod loss;

pub use arrival::{filtering_step, spd_inverse, Arrival};
pub use loss::Loss;

use super::{weighted_sq, Bounds, CostDerivatives, Ocp, StageHessian};
use crate::model::{
    angle_outputs, lift, wrap_angle, Discretized, Measurement, Scalar, StepDerivatives, StepModel,
};
use nalgebra::{SMatrix, SVector};
use num_dual::{DualSVec64, HyperDualSVec64};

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
        if self.ny == 0 {
            if self.measurements.is_empty() && self.controls.is_empty() {
                0
            } else {
                self.controls.len() + 1
            }
        } else {
            self.measurements.len() / self.ny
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

    /// The model's prediction `F(x, u)` from stage `k`'s state with decision input `v`.
    #[inline]
    pub fn predict<S: Scalar>(&self, k: usize, x: &[S; NX], v: &[S; NV]) -> [S; NX] {
        if self.is_single_measurement() {
            return *x;
        }
        match self.form {
            NoiseForm::Actuator => {
                let u: [S; NU] = std::array::from_fn(|i| v[i]);
                self.model.step(x, &u)
            }
            NoiseForm::Additive => {
                let um = &self.controls[k];
                let u: [S; NU] = std::array::from_fn(|i| lift(um[i]));
                let mut next = self.model.step(x, &u);
                for i in 0..NX {
                    next[i] += v[i];
                }
                next
            }
        }
    }

    /// The Jacobian `dF/dx` at stage `k` and the process-noise covariance as it reaches
    /// the state (`B W^-1 B'` for the actuator form, `W^-1` for the additive one), at
    /// `(x, v)`: the ingredients of the propagated arrival cost.
    pub fn transition_covariance(
        &self,
        k: usize,
        x: &[f64; NX],
        v: &[f64; NV],
    ) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NX>) {
        let cov = noise_covariance(&self.input_weight, self.input_diagonal);
        match self.form {
            NoiseForm::Actuator => {
                let u: [f64; NU] = std::array::from_fn(|i| v[i]);
                let (_, a, b) = crate::model::step_jacobians(&self.model, x, &u);
                let bv: SMatrix<f64, NX, NV> = SMatrix::from_fn(|r, c| b[(r, c)]);
                (a, bv * cov * bv.transpose())
            }
            NoiseForm::Additive => {
                let (_, a, _) = crate::model::step_jacobians(&self.model, x, &self.controls[k]);
                let q: SMatrix<f64, NX, NX> = SMatrix::from_fn(|r, c| cov[(r, c)]);
                (a, q)
            }
        }
    }

    /// The Gaussian information `H' V H` of the measurement of stage `k` at `x` (masked
    /// channels left out, robust losses at their quadratic limit).
    pub fn measurement_information(&self, k: usize, x: &[f64; NX]) -> SMatrix<f64, NX, NX> {
        self.measurement_linearization(k, x).0
    }

    /// The Gaussian linearisation of the measurement of stage `k` at `x`: the information
    /// `H' V H` and the weighted residual `H' V (y - h(x))` (masked channels left out,
    /// angle residuals wrapped, robust losses at their quadratic limit).
    pub fn measurement_linearization(
        &self,
        k: usize,
        x: &[f64; NX],
    ) -> (SMatrix<f64, NX, NX>, SVector<f64, NX>) {
        let mut info = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SVector::<f64, NX>::zeros();
        if !self.has_measurement(k) || k >= self.measurement_count() {
            return (info, b);
        }
        let xd: [DualSVec64<NX>; NX] =
            std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
        self.with_measurement(&xd, |hs| {
            for (i, &hi) in hs.iter().enumerate() {
                let wi = self.output_weight(k, i);
                if wi != 0.0 {
                    let ri = self.residual(k, i, hi);
                    // d r / dx = -H_i.
                    let j: SVector<f64, NX> =
                        ri.eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
                    info += j * j.transpose() * wi;
                    b -= j * (wi * ri.re);
                }
            }
        });
        (info, b)
    }

    /// The difference `a - b` of two states, angle components wrapped.
    pub fn state_difference(&self, a: &[f64; NX], b: &[f64; NX]) -> [f64; NX] {
        self.arrival_difference(a, b)
    }

    /// The weight of output `i` at stage `k` (zero when masked).
    #[inline]
    fn output_weight(&self, k: usize, i: usize) -> f64 {
        if self.masks[k * self.ny + i] {
            self.measurement_weight[i]
        } else {
            0.0
        }
    }

    /// Calls `f` with `h(x)`, evaluated in a stack buffer for small sensors.
    #[inline]
    fn with_measurement<S: Scalar, R>(&self, x: &[S; NX], f: impl FnOnce(&[S]) -> R) -> R {
        let ny = self.ny;
        if ny <= INLINE_OUTPUTS {
            let mut buf = [S::from(0.0); INLINE_OUTPUTS];
            self.sensor.measure_into(x, &mut buf[..ny]);
            f(&buf[..ny])
        } else {
            let mut buf = vec![S::from(0.0); ny];
            self.sensor.measure_into(x, &mut buf);
            f(&buf)
        }
    }

    /// The residual `y_k,i - h_i` (wrapped for angle outputs).
    #[inline]
    fn residual<S: Scalar>(&self, k: usize, i: usize, h: S) -> S {
        let e = lift::<S>(self.measurements[k * self.ny + i]) - h;
        if self.output_angles[i] {
            wrap_angle(e)
        } else {
            e
        }
    }

    /// Whether stage `k` carries a measurement (every stage but the pinned copy of the
    /// single-measurement window).
    #[inline]
    fn has_measurement(&self, k: usize) -> bool {
        !(k == 1 && self.is_single_measurement())
    }

    #[inline]
    fn measurement_cost<S: Scalar>(&self, k: usize, x: &[S; NX]) -> S {
        if !self.has_measurement(k) {
            return lift(0.0);
        }
        self.with_measurement(x, |h| {
            let mut acc = S::from(0.0);
            for (i, &hi) in h.iter().enumerate() {
                let w = self.output_weight(k, i);
                if w != 0.0 {
                    let r = self.residual(k, i, hi);
                    acc += self.losses[i].value(r * r * w);
                }
            }
            acc
        })
    }

    fn arrival_difference<S: Scalar>(&self, x: &[S; NX], mean: &[f64; NX]) -> [S; NX] {
        std::array::from_fn(|i| {
            let d = x[i] - mean[i];
            if self.state_angles[i] {
                wrap_angle(d)
            } else {
                d
            }
        })
    }

    fn arrival_cost<S: Scalar>(&self, x: &[S; NX]) -> S {
        let mut cost = lift(0.0);
        if let Some((xbar, p)) = &self.arrival {
            cost += weighted_sq(&self.arrival_difference(x, xbar), p);
        }
        if let Some(a) = &self.arrival_dense {
            let e = self.arrival_difference(x, &a.mean);
            for i in 0..NX {
                for j in 0..NX {
                    if a.weight[(i, j)] != 0.0 {
                        cost += e[i] * e[j] * a.weight[(i, j)];
                    }
                }
            }
        }
        cost
    }

    fn has_arrival(&self) -> bool {
        self.arrival.is_some() || self.arrival_dense.is_some()
    }

    /// The arrival cost's value, gradient and (constant) Hessian added in place.
    fn add_arrival(
        &self,
        x: &[f64; NX],
        v: &mut f64,
        g: &mut SVector<f64, NX>,
        h: &mut SMatrix<f64, NX, NX>,
    ) {
        if let Some((xbar, p)) = &self.arrival {
            let e = self.arrival_difference(x, xbar);
            for i in 0..NX {
                *v += p[i] * e[i] * e[i];
                g[i] += 2.0 * p[i] * e[i];
                h[(i, i)] += 2.0 * p[i];
            }
        }
        if let Some(a) = &self.arrival_dense {
            let e = SVector::from(self.arrival_difference(x, &a.mean));
            let we = a.weight * e;
            *v += e.dot(&we);
            *g += we * 2.0;
            *h += a.weight * 2.0;
        }
    }

    /// The arrival cost's Hessian.
    fn arrival_hessian(&self) -> SMatrix<f64, NX, NX> {
        let mut h = SMatrix::zeros();
        if let Some((_, p)) = &self.arrival {
            h += SMatrix::from_diagonal(&(*p).into()) * 2.0;
        }
        if let Some(a) = &self.arrival_dense {
            h += a.weight * 2.0;
        }
        h
    }

    /// Value, gradient and exact Hessian of the state-only part of the cost at stage `k`
    /// (measurement term, plus the arrival cost at the first stage): from the sensor's
    /// hand-written derivatives when it has them, else in one hyper-dual pass.
    fn state_cost_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        with_arrival: bool,
    ) -> (f64, SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        if let Some(mut d) = self.state_cost_from_sensor(k, x) {
            if with_arrival {
                self.add_arrival(x, &mut d.0, &mut d.1, &mut d.2);
            }
            return d;
        }
        type Hd<const N: usize> = HyperDualSVec64<N, N>;
        let xd: [Hd<NX>; NX] =
            std::array::from_fn(|i| Hd::<NX>::from_re(x[i]).derivative1(i).derivative2(i));
        let mut c = self.measurement_cost(k, &xd);
        if with_arrival {
            c += self.arrival_cost(&xd);
        }
        (
            c.re,
            c.eps1.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1),
            c.eps1eps2
                .unwrap_generic(nalgebra::Const::<NX>, nalgebra::Const::<NX>),
        )
    }

    /// The measurement cost from the sensor's hand-written derivatives: with
    /// `z_i = w_i r_i^2`, `r = y - h(x)`, `grad z_i = -2 w_i r_i grad h_i` and
    /// `hess z_i = 2 w_i (grad h_i grad h_i' - r_i hess h_i)`; the loss adds
    /// `rho' hess z + rho'' grad z grad z'`. `None` when the sensor has none.
    fn state_cost_from_sensor(
        &self,
        k: usize,
        x: &[f64; NX],
    ) -> Option<(f64, SVector<f64, NX>, SMatrix<f64, NX, NX>)> {
        let mut value = 0.0;
        let mut g = SVector::<f64, NX>::zeros();
        let mut h = SMatrix::<f64, NX, NX>::zeros();
        if !self.has_measurement(k) {
            return Some((value, g, h));
        }
        let mut sink = |i: usize, hi: f64, grad: &SVector<f64, NX>, hess: &SMatrix<f64, NX, NX>| {
            let w = self.output_weight(k, i);
            if w == 0.0 {
                return;
            }
            let r = self.residual(k, i, hi);
            match self.losses[i] {
                Loss::Quadratic => {
                    value += w * r * r;
                    g -= grad * (2.0 * w * r);
                    h += (grad * grad.transpose() - hess * r) * (2.0 * w);
                }
                loss => {
                    let (rho, d1, d2) = loss.derivatives(w * r * r);
                    let gz = grad * (-2.0 * w * r);
                    value += rho;
                    g += gz * d1;
                    h += (grad * grad.transpose() - hess * r) * (2.0 * w * d1)
                        + gz * gz.transpose() * d2;
                }
            }
        };
        if !self.sensor.measure_derivatives(x, &mut sink) {
            return None;
        }
        Some((value, g, h))
    }

    /// The Gauss-Newton Hessian `2 J' V J` of the measurement cost at stage `k`, each
    /// channel scaled by `rho'` of its loss when `robust` (iteratively reweighted).
    fn measurement_gn(&self, k: usize, x: &[f64; NX], robust: bool) -> SMatrix<f64, NX, NX> {
        if !self.has_measurement(k) {
            return SMatrix::zeros();
        }
        let xd: [DualSVec64<NX>; NX] =
            std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
        self.with_measurement(&xd, |hs| {
            let mut h = SMatrix::<f64, NX, NX>::zeros();
            for (i, &hi) in hs.iter().enumerate() {
                let wi = self.output_weight(k, i);
                if wi != 0.0 {
                    let ri = self.residual(k, i, hi);
                    let scale = if robust {
                        self.losses[i].derivatives(wi * ri.re * ri.re).1
                    } else {
                        1.0
                    };
                    let j: SVector<f64, NX> =
                        ri.eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
                    h += j * j.transpose() * (2.0 * wi * scale);
                }
            }
            h
        })
    }

    /// The process-noise cost `|v - c_k|^2_W` and its gradient at stage `k`.
    fn input_cost<S: Scalar>(&self, k: usize, v: &[S; NV]) -> S {
        let c = self.nominal_input(k);
        let e: [S; NV] = std::array::from_fn(|i| v[i] - c[i]);
        if self.is_single_measurement() {
            // The dummy input of the pinned stage: held at zero.
            let mut acc = lift(0.0);
            for ei in &e {
                acc += *ei * *ei;
            }
            return acc;
        }
        if self.input_diagonal {
            let w: [f64; NV] = std::array::from_fn(|i| self.input_weight[(i, i)]);
            return weighted_sq(&e, &w);
        }
        let mut acc = lift(0.0);
        for i in 0..NV {
            for j in 0..NV {
                if self.input_weight[(i, j)] != 0.0 {
                    acc += e[i] * e[j] * self.input_weight[(i, j)];
                }
            }
        }
        acc
    }

    /// The Hessian of [`Self::input_cost`] (constant).
    fn input_hessian(&self) -> SMatrix<f64, NV, NV> {
        if self.is_single_measurement() {
            SMatrix::identity() * 2.0
        } else {
            self.input_weight * 2.0
        }
    }
}

/// `W^-1` for a process-noise weight, read as an inverse covariance: `1 / w_i` on a
/// diagonal (zero where `w_i = 0`: no noise modelled there), else the inverse (zero if
/// singular).
fn noise_covariance<const N: usize>(w: &SMatrix<f64, N, N>, diagonal: bool) -> SMatrix<f64, N, N> {
    if diagonal {
        SMatrix::from_fn(|i, j| {
            if i == j && w[(i, i)] > 0.0 {
                1.0 / w[(i, i)]
            } else {
                0.0
            }
        })
    } else {
        spd_inverse(w).unwrap_or_else(SMatrix::zeros)
    }
}

impl<F, H, const NX: usize, const NU: usize, const NV: usize> Ocp<NX, NV>
    for MheProblem<F, H, NX, NU, NV>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    fn horizon(&self) -> usize {
        if self.is_single_measurement() {
            1
        } else {
            self.controls.len()
        }
    }

    fn fixed_initial_state(&self) -> Option<[f64; NX]> {
        None
    }

    #[inline]
    fn dynamics<S: Scalar>(&self, k: usize, x: &[S; NX], v: &[S; NV]) -> [S; NX] {
        self.predict(k, x, v)
    }

    #[inline]
    fn dynamics_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        v: &[f64; NV],
        lam: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NV>> {
        if self.is_single_measurement() {
            return Some(StepDerivatives {
                f: SVector::from(*x),
                a: SMatrix::identity(),
                b: SMatrix::zeros(),
                hxx: SMatrix::zeros(),
                hux: SMatrix::zeros(),
                huu: SMatrix::zeros(),
            });
        }
        match self.form {
            NoiseForm::Actuator => {
                let u: [f64; NU] = std::array::from_fn(|i| v[i]);
                let d = self.model.step_derivatives(x, &u, lam)?;
                Some(StepDerivatives {
                    f: d.f,
                    a: d.a,
                    b: SMatrix::from_fn(|r, c| d.b[(r, c)]),
                    hxx: d.hxx,
                    hux: SMatrix::from_fn(|r, c| d.hux[(r, c)]),
                    huu: SMatrix::from_fn(|r, c| d.huu[(r, c)]),
                })
            }
            NoiseForm::Additive => {
                let d = self.model.step_derivatives(x, &self.controls[k], lam)?;
                Some(StepDerivatives {
                    f: SVector::from_fn(|i, _| d.f[i] + v[i]),
                    a: d.a,
                    b: SMatrix::from_fn(|r, c| if r == c { 1.0 } else { 0.0 }),
                    hxx: d.hxx,
                    hux: SMatrix::zeros(),
                    huu: SMatrix::zeros(),
                })
            }
        }
    }

    fn stage_cost<S: Scalar>(&self, k: usize, x: &[S; NX], v: &[S; NV]) -> S {
        let mut cost = self.measurement_cost(k, x) + self.input_cost(k, v);
        if k == 0 {
            cost += self.arrival_cost(x);
        }
        cost
    }

    #[inline]
    fn terminal_cost<S: Scalar>(&self, x: &[S; NX]) -> S {
        self.measurement_cost(self.horizon(), x)
    }

    fn state_bounds(&self, _k: usize) -> Bounds<NX> {
        self.state_bounds
    }

    fn control_bounds(&self, _k: usize) -> Bounds<NV> {
        if self.is_single_measurement() {
            Bounds::free()
        } else {
            self.control_bounds
        }
    }

    fn gauss_newton_stage(
        &self,
        k: usize,
        x: &[f64; NX],
        _v: &[f64; NV],
        h: &mut StageHessian<NX, NV>,
    ) -> bool {
        h.xx = self.measurement_gn(k, x, true);
        if k == 0 {
            h.xx += self.arrival_hessian();
        }
        h.ux = SMatrix::zeros();
        h.uu = self.input_hessian();
        true
    }

    fn stage_cost_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        v: &[f64; NV],
        out: &mut CostDerivatives<NX, NV>,
    ) -> bool {
        // The cost separates into a state part (measurement, arrival) and a quadratic
        // input part, so one hyper-dual pass over the state suffices.
        let (value, gx, hxx) = self.state_cost_derivatives(k, x, k == 0 && self.has_arrival());
        let c = self.nominal_input(k);
        let e = SVector::<f64, NV>::from_fn(|i, _| v[i] - c[i]);
        let huu = self.input_hessian();
        let gu = huu * e;
        out.value = value + 0.5 * e.dot(&gu);
        out.grad_x = gx;
        out.grad_u = gu;
        out.hessian.xx = hxx;
        out.hessian.ux = SMatrix::zeros();
        out.hessian.uu = huu;
        true
    }

    fn terminal_cost_derivatives(&self, x: &[f64; NX], out: &mut CostDerivatives<NX, NV>) -> bool {
        let (value, gx, hxx) = self.state_cost_derivatives(self.horizon(), x, false);
        out.value = value;
        out.grad_x = gx;
        out.grad_u.fill(0.0);
        out.hessian.xx = hxx;
        true
    }

    fn gauss_newton_terminal(&self, x: &[f64; NX], h: &mut SMatrix<f64, NX, NX>) -> bool {
        *h = self.measurement_gn(self.horizon(), x, true);
        true
    }
}
