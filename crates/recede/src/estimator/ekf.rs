//! The extended Kalman filter ([`crate::ekf::Ekf`]) as the closed loop's [`Estimator`],
//! the baseline to compare the MHE against on the same seeds.
//!
//! Start-up: while the loop reports the ground truth (`observe_known`, the seed's start-up)
//! the filter holds the truth with its prior covariance. In the growing start-up the filter
//! starts from the scenario's start with that covariance and uses every measurement from
//! the first one on.

use super::{Estimator, EstimatorStep, FilterFailure, Outcome};
use crate::ekf::ExtendedKalman;
use crate::model::{Measurement, StepModel};
use nalgebra::{SMatrix, SVector};
use std::time::Instant;

/// The EKF in the closed loop.
#[derive(Debug, Clone)]
pub struct EkfEstimator<F, H, const NX: usize, const NU: usize> {
    ekf: ExtendedKalman<F, H, NX, NU>,
    prior_variance: [f64; NX],
    growing: bool,
}

impl<F, H, const NX: usize, const NU: usize> EkfEstimator<F, H, NX, NU>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    /// The estimator over `ekf`; `prior_variance` is the diagonal covariance it restarts
    /// with while the truth is known, and `growing` whether it also updates with the first
    /// measurement (the growing start-up).
    pub fn new(
        ekf: ExtendedKalman<F, H, NX, NU>,
        prior_variance: [f64; NX],
        growing: bool,
    ) -> Self {
        Self {
            ekf,
            prior_variance,
            growing,
        }
    }

    /// The underlying filter.
    pub fn ekf(&self) -> &ExtendedKalman<F, H, NX, NU> {
        &self.ekf
    }

    fn prior(&self) -> SMatrix<f64, NX, NX> {
        SMatrix::from_diagonal(&SVector::from(self.prior_variance))
    }

    /// Restarts at `x` with the prior covariance; a non-finite `x` keeps the current state.
    fn hold(&mut self, x: [f64; NX]) {
        let prior = self.prior();
        if self.ekf.reset(x, prior).is_err() {
            let current = self.ekf.state();
            // The current state is finite (the filter refuses non-finite results).
            let _ = self.ekf.reset(current, prior);
        }
    }
}

impl<F, H, const NX: usize, const NU: usize> Estimator<NX, NU> for EkfEstimator<F, H, NX, NU>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    fn name(&self) -> &'static str {
        "ekf"
    }

    fn start(&mut self, x0: [f64; NX], y0: &[f64]) {
        self.hold(x0);
        if self.growing {
            // A refused update leaves the prior as it is.
            let _ = self.ekf.update(y0);
        }
    }

    fn observe_known(&mut self, _u_cmd: [f64; NU], _y: &[f64], x_true: [f64; NX]) {
        self.hold(x_true);
    }

    fn update(&mut self, u_cmd: [f64; NU], y: &[f64]) -> EstimatorStep<NX> {
        let started = Instant::now();
        // A refused step leaves the filter as it was: after a refused update the estimate
        // is the model prediction, after a refused prediction the previous estimate.
        let result = self.ekf.predict(&u_cmd).and_then(|()| self.ekf.update(y));
        let outcome = match &result {
            Ok(_) => Outcome::Filtered,
            Err(e) => Outcome::FilterFailed(FilterFailure::from(e)),
        };
        EstimatorStep {
            estimate: self.ekf.state(),
            outcome,
            iterations: 0,
            time_s: started.elapsed().as_secs_f64(),
            fallback: result.is_err(),
        }
    }

    fn estimate(&self) -> [f64; NX] {
        self.ekf.state()
    }
}
