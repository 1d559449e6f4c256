//! The extended Kalman filter ([`crate::ekf::Ekf`]) as the closed loop's
//! [`StateEstimator`], the baseline to compare the MHE against on the same seeds.
//!
//! Noise covariances are the statistically proper ones, whatever the scenario's MHE
//! `weighting`: the actuator noise `diag(noise.actuator_std^2)` enters the prediction through
//! the control Jacobian, `R = diag(noise.sensor_std^2)`. The estimator's state bounds do not
//! apply (a Kalman filter has none).
//!
//! Start-up: in the seed mode the loop reports the ground truth (`observe_known`) until the
//! MHE's window would be full; the filter then holds the truth with the covariance
//! `diag(estimator.prior_std^2)`. In the growing mode the filter starts from the scenario's
//! start with that covariance as its prior and uses every measurement from the first one on.

use super::estimator::{EstimatorStep, StateEstimator};
use crate::ekf::{Ekf, EkfError};
use crate::model::{Discretized, RangeBearing, Unicycle};
use crate::scenario::{Scenario, Startup};
use crate::solver::SolveStatus;
use nalgebra::{SMatrix, SVector};
use std::time::Instant;

/// The EKF for the unicycle and the range-bearing sensor at the origin.
#[derive(Debug, Clone)]
pub struct EkfEstimator {
    ekf: Ekf<Unicycle, RangeBearing, 3, 2>,
    prior_variance: [f64; 3],
    growing: bool,
}

impl EkfEstimator {
    /// The filter of `scenario`: its model and integrator, noise standard deviations,
    /// `estimator.prior_std` and start-up mode.
    pub fn new(scenario: &Scenario) -> Result<Self, EkfError> {
        let model = Discretized::new(Unicycle, scenario.dt, scenario.integrator);
        let prior_variance = scenario.estimator.prior_std.map(|s| s * s);
        let ekf = Ekf::new(
            model,
            RangeBearing::default(),
            scenario.start,
            prior_variance,
            scenario.noise.actuator_std,
            &scenario.noise.sensor_std,
        )?;
        Ok(Self {
            ekf,
            prior_variance,
            growing: scenario.estimator.startup == Startup::Growing,
        })
    }

    /// The underlying filter.
    pub fn ekf(&self) -> &Ekf<Unicycle, RangeBearing, 3, 2> {
        &self.ekf
    }

    fn prior(&self) -> SMatrix<f64, 3, 3> {
        SMatrix::from_diagonal(&SVector::from(self.prior_variance))
    }

    /// Restarts at `x` with the prior covariance; a non-finite `x` keeps the current state.
    fn hold(&mut self, x: [f64; 3]) {
        let prior = self.prior();
        if self.ekf.reset(x, prior).is_err() {
            let current = self.ekf.state();
            // The current state is finite (the filter refuses non-finite results).
            let _ = self.ekf.reset(current, prior);
        }
    }
}

impl StateEstimator for EkfEstimator {
    fn start(&mut self, x0: [f64; 3], y0: [f64; 2]) {
        self.hold(x0);
        if self.growing {
            // A refused update leaves the prior as it is.
            let _ = self.ekf.update(&y0);
        }
    }

    fn observe_known(&mut self, _u_cmd: [f64; 2], _y: [f64; 2], x_true: [f64; 3]) {
        self.hold(x_true);
    }

    fn update(&mut self, u_cmd: [f64; 2], y: [f64; 2]) -> EstimatorStep {
        let started = Instant::now();
        // A refused step leaves the filter as it was: after a refused update the estimate
        // is the model prediction, after a refused prediction the previous estimate.
        let result = self.ekf.predict(&u_cmd).and_then(|()| self.ekf.update(&y));
        let status = match result {
            Ok(_) => SolveStatus::Converged,
            Err(EkfError::NonFinite(_)) => SolveStatus::NonFinite,
            Err(EkfError::SingularInnovation) => SolveStatus::Stalled,
            Err(EkfError::InvalidNoise { .. } | EkfError::Length { .. }) => {
                SolveStatus::InvalidProblem
            }
        };
        EstimatorStep {
            estimate: self.ekf.state(),
            status,
            iterations: 0,
            time_s: started.elapsed().as_secs_f64(),
            fallback: result.is_err(),
        }
    }
}
