//! The estimation limit of a Monte Carlo run: the posterior Cramér-Rao bound
//! ([`crate::estimation_limit`]) along the run's true trajectory, for any scenario.
//!
//! [`cramer_rao_bound`] is a [`BoundFn`](super::BoundFn) for [`Options::bound`](super::Options):
//! per run, the information recursion with the Jacobians at the truth (the recorded true
//! states and the applied controls), with the scenario's Gaussian noise (actuator
//! `noise.actuator_std` on the controls, `sensor_std` on each output; no additive process
//! noise) and the sensors' informative flags of the measurements the estimator received.
//! The result, per state, is `sqrt(mean_k P_k[i][i])` over the same times as the run's RMSE
//! (the times an estimator produced the estimate, and the final one), so that
//! RMSE / bound is the estimator's distance to the limit.
//!
//! The bound starts from what is true of the start:
//! - **growing start-up, drawn start** (`noise.start_std`): the experiment is
//!   `x_0 ~ N(start, diag(start_std^2))`, every measurement noisy from `y_0` on (the loop
//!   adds the noise's first-measurement draw to `y_0`), and the estimator starting from
//!   `start` with its prior `diag(estimator.prior_std^2)`. The bound starts at time 0 from
//!   `P0 = diag(start_std^2)`, the covariance of the TRUE start, and absorbs `y_0` with the
//!   scenario's `sensor_std`. It is on the mean squared error of any estimator under that
//!   true distribution, so it holds whatever prior the estimator assumes: with
//!   `prior_std = start_std` the estimator's prior is the truth's distribution (on a
//!   linear-Gaussian scenario the Kalman filter then attains the bound), a mismatched prior
//!   is one more way of being a suboptimal estimator.
//! - **growing start-up, start at `start`**: the truth starts at the estimator's prior
//!   mean, so the initial state is known exactly and the bound starts at time 0 from
//!   `P0 = 0` (`y_0`, noise-free then, adds nothing to a known state). (Starting from
//!   `diag(prior_std^2)` would describe a drawn start; with the prior mean equal to the
//!   truth the estimators beat that "bound", by 10-30 % on the seed task.)
//! - **seed start-up**: the truth is known until time `horizon - 1` (the loop hands it and
//!   noise-free measurements to the estimator), so the bound starts there from `P = 0` and
//!   the first measurement it absorbs is the first noisy one, at time `horizon`; a drawn
//!   start changes nothing.
//!
//! The Jacobians are taken along each run's own truth and the per-run bound is averaged over
//! the runs; on a nonlinear scenario that is the usual trajectory-conditional form of the
//! recursion, not the expectation over the start's distribution (where the sensor is most
//! nonlinear, near a beacon, the two differ).
//!
//! The bound is for the scenario's Gaussian noise model: the run's own noise draws are not
//! used, only their distribution.

use nalgebra::SMatrix;

use crate::estimation_limit::{posterior_cramer_rao, TrueNoise};
use crate::model::{Measurement, StepModel};
use crate::scenario::build::{try_sensors, visit_model, ModelVisitor};
use crate::scenario::{Scenario, Startup};
use crate::sim::{RunRecord, SimError};

/// The per-state bound on the RMSE of the run `record` of `scenario` (see the module
/// documentation), or `None` when the run has no estimator step or the recursion fails (a
/// non-finite Jacobian at the truth, say).
pub fn cramer_rao_bound(scenario: &Scenario, record: &RunRecord) -> Option<Vec<f64>> {
    bound_trace(scenario, record)
        .ok()
        .flatten()
        .map(|t| t.rms())
}

/// The bound at every time of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundTrace {
    /// The first time the bound covers (0, or `horizon - 1` with the seed start-up).
    pub first: usize,
    /// `diag P_k` for `k = first ..= K` (`K` the run's steps), after that time's measurement.
    pub variance: Vec<Vec<f64>>,
    /// Whether time `first + i` counts in the run's RMSE (an estimator produced it).
    pub counted: Vec<bool>,
}

impl BoundTrace {
    /// `sqrt(mean diag P)` over the counted times, per state.
    pub fn rms(&self) -> Vec<f64> {
        let nx = self.variance.first().map_or(0, Vec::len);
        let n = self.counted.iter().filter(|&&c| c).count().max(1) as f64;
        (0..nx)
            .map(|i| {
                let sum: f64 = self
                    .variance
                    .iter()
                    .zip(&self.counted)
                    .filter(|(_, &c)| c)
                    .map(|(v, _)| v[i])
                    .sum();
                (sum / n).sqrt()
            })
            .collect()
    }
}

/// The bound along the run `record` of `scenario`: `Ok(None)` when no estimator step
/// counts in the run's RMSE (a run that starts at the goal).
pub fn bound_trace(scenario: &Scenario, record: &RunRecord) -> Result<Option<BoundTrace>, String> {
    visit_model(scenario, Visitor { scenario, record }).map_err(|e| e.to_string())?
}

struct Visitor<'a> {
    scenario: &'a Scenario,
    record: &'a RunRecord,
}

fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(0.0))
}

impl ModelVisitor for Visitor<'_> {
    type Output = Result<Option<BoundTrace>, String>;

    fn visit<F, const NX: usize, const NU: usize>(self, model: F) -> Result<Self::Output, SimError>
    where
        F: StepModel<NX, NU> + Clone + Send + 'static,
    {
        let (s, r) = (self.scenario, self.record);
        let sensors = try_sensors(s).map_err(|e| SimError::Estimator(e.to_string()))?;
        let ny = Measurement::<NX>::outputs(&sensors);
        let big_k = r.steps.len();
        let mut truth: Vec<[f64; NX]> = r.steps.iter().map(|st| arr(&st.truth)).collect();
        truth.push(arr(&r.final_truth));
        let controls: Vec<[f64; NU]> = r.steps.iter().map(|st| arr(&st.control_applied)).collect();
        // The flags of what the estimator received; the final measurement is not recorded,
        // so its flags come from the noise-free one.
        let mut flags = vec![true; (big_k + 1) * ny];
        for (k, st) in r.steps.iter().enumerate() {
            let out = &mut flags[k * ny..(k + 1) * ny];
            Measurement::<NX>::informative(&sensors, &st.measurement, out);
        }
        let final_y = crate::model::measure(&sensors, &truth[big_k]);
        Measurement::<NX>::informative(&sensors, &final_y, &mut flags[big_k * ny..]);
        let known = if s.estimator.startup == Startup::Seed {
            s.estimator.horizon
        } else {
            0
        };
        // The covariance of the truth at `first`: known there (the seed start-up hands it
        // over, or it is the prior mean), unless the noise draws it.
        let first = known.saturating_sub(1);
        let prior = if known == 0 && !s.noise.start_std.is_empty() {
            let variance = arr::<NX>(&s.noise.start_std).map(|v| v * v);
            SMatrix::<f64, NX, NX>::from_diagonal(&variance.into())
        } else {
            SMatrix::<f64, NX, NX>::zeros()
        };
        let counted: Vec<bool> = (first..=big_k)
            .map(|k| match r.steps.get(k) {
                Some(st) => st.estimator.is_some(),
                // The final estimate is an estimator's unless the truth was still known.
                None => k >= known && k > 0,
            })
            .collect();
        if first > big_k || !counted.iter().any(|&c| c) {
            return Ok(Ok(None));
        }
        let actuator = arr::<NU>(&s.noise.actuator_std).map(|v| v * v);
        let noise = TrueNoise {
            actuator: SMatrix::from_diagonal(&actuator.into()),
            additive: SMatrix::zeros(),
            sensor: s.sensor_std().iter().map(|v| v * v).collect(),
        };
        let p = match posterior_cramer_rao(
            &model,
            &sensors,
            &truth[first..],
            &controls[first..],
            &flags[first * ny..],
            &noise,
            prior,
        ) {
            Ok(p) => p,
            Err(e) => return Ok(Err(e.to_string())),
        };
        let variance = p
            .iter()
            .map(|p| (0..NX).map(|i| p[(i, i)].max(0.0)).collect())
            .collect();
        Ok(Ok(Some(BoundTrace {
            first,
            variance,
            counted,
        })))
    }
}
