//! The estimation limit: the posterior Cramér-Rao bound (Tichavský, Muravchik & Nehorai
//! 1998) along a true trajectory, the smallest error covariance any estimator can reach.
//!
//! For a model `x+ = F(x, u + a) + w` with Gaussian actuator noise `a ~ N(0, S)`, additive
//! process noise `w ~ N(0, Q)` and a sensor `y = h(x) + e`, `e ~ N(0, R)` (diagonal), the
//! bound's information recursion with the Jacobians taken at the truth equals the Kalman
//! covariance recursion along the truth:
//!
//! ```text
//! P- = A P A' + B S B' + Q                     A = dF/dx, B = dF/du at (x_k, u_k)
//! P  = P- - P- H' (H P- H' + R)^-1 H P-         H = dh/dx at x_{k+1}
//! ```
//!
//! (the exact information form for additive Gaussian noise when the Jacobians are at the
//! truth; see the paper's section on nonlinear filtering). The covariance form handles a
//! singular process covariance and a known initial state (`P0 = 0`) without inverses.
//! Masked outputs (see [`Measurement::informative`]) carry no information. The recursion
//! starts from the estimator's own prior `P0` and absorbs the first measurement `y_0`.
//!
//! This module is pure linear algebra over the linearisations: the Monte Carlo driver runs
//! it along each true trajectory and reports every estimator's RMSE as a ratio to
//! `sqrt(diag P)`.

use crate::model::{step_jacobians, Measurement, StepModel};
use nalgebra::{DMatrix, SMatrix};
use num_dual::DualSVec64;

/// Why a bound step was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimitError {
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
    /// A variance is not finite and positive (an informative channel needs `R > 0`).
    #[error("sensor_variance[{index}]: must be finite and > 0, got {value}")]
    InvalidVariance {
        /// The channel.
        index: usize,
        /// The rejected value.
        value: f64,
    },
    /// A number in the recursion is not finite (a Jacobian at the truth, say).
    #[error("non-finite number in the {0}")]
    NonFinite(&'static str),
}

/// The bound's covariance `P` (the inverse of the Fisher information), advanced one
/// linearisation at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct CramerRao<const NX: usize> {
    p: SMatrix<f64, NX, NX>,
}

impl<const NX: usize> CramerRao<NX> {
    /// Starts from the estimator's prior covariance `P0` (zero: a known initial state).
    pub fn new(prior: SMatrix<f64, NX, NX>) -> Self {
        Self {
            p: (prior + prior.transpose()) * 0.5,
        }
    }

    /// The bound on the error covariance now.
    pub fn covariance(&self) -> &SMatrix<f64, NX, NX> {
        &self.p
    }

    /// The bound on each component's RMS error, `sqrt(diag P)`.
    pub fn std(&self) -> [f64; NX] {
        std::array::from_fn(|i| self.p[(i, i)].max(0.0).sqrt())
    }

    /// The time update `P <- A P A' + Qx` (`Qx = B S B' + Q`, positive semidefinite).
    pub fn predict(
        &mut self,
        a: &SMatrix<f64, NX, NX>,
        qx: &SMatrix<f64, NX, NX>,
    ) -> Result<(), LimitError> {
        let p = a * self.p * a.transpose() + qx;
        let p = (p + p.transpose()) * 0.5;
        if p.iter().any(|v| !v.is_finite()) {
            return Err(LimitError::NonFinite("predicted bound"));
        }
        self.p = p;
        Ok(())
    }

    /// The measurement update with the Jacobian `h` (`NY x NX`), the sensor variances and
    /// the informative flags: `P <- P - P H' (H P H' + R)^-1 H P` over the informative rows.
    pub fn update(
        &mut self,
        h: &DMatrix<f64>,
        variance: &[f64],
        informative: &[bool],
    ) -> Result<(), LimitError> {
        let ny = h.nrows();
        for (name, got) in [
            ("sensor_variance", variance.len()),
            ("informative", informative.len()),
        ] {
            if got != ny {
                return Err(LimitError::Length {
                    name,
                    expected: ny,
                    got,
                });
            }
        }
        let rows: Vec<usize> = (0..ny).filter(|&i| informative[i]).collect();
        if rows.is_empty() {
            return Ok(());
        }
        for &i in &rows {
            let value = variance[i];
            if !value.is_finite() || value <= 0.0 {
                return Err(LimitError::InvalidVariance { index: i, value });
            }
        }
        let m = rows.len();
        let hm = DMatrix::from_fn(m, NX, |r, c| h[(rows[r], c)]);
        if hm.iter().any(|v| !v.is_finite()) {
            return Err(LimitError::NonFinite("measurement Jacobian"));
        }
        let p = DMatrix::from_iterator(NX, NX, self.p.iter().copied());
        let mut s = &hm * &p * hm.transpose();
        for (r, &i) in rows.iter().enumerate() {
            s[(r, r)] += variance[i];
        }
        let s = (&s + s.transpose()) * 0.5;
        let chol = s
            .cholesky()
            .ok_or(LimitError::NonFinite("innovation covariance"))?;
        let hp = &hm * &p;
        let pn = &p - hp.transpose() * chol.solve(&hp);
        let pn = (&pn + pn.transpose()) * 0.5;
        let pn = SMatrix::<f64, NX, NX>::from_iterator(pn.iter().copied());
        if pn.iter().any(|v| !v.is_finite()) {
            return Err(LimitError::NonFinite("updated bound"));
        }
        self.p = pn;
        Ok(())
    }
}

/// The noise of the true system, as the bound needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueNoise<const NX: usize, const NU: usize> {
    /// Covariance `S` of the actuator noise added to the commanded controls.
    pub actuator: SMatrix<f64, NU, NU>,
    /// Covariance `Q` of additive process noise on the state.
    pub additive: SMatrix<f64, NX, NX>,
    /// Variances of the sensor noise, one per output (each `> 0`).
    pub sensor: Vec<f64>,
}

/// The bound along a true trajectory: `truth` holds `x_0..x_K`, `controls` the `K` applied
/// controls (the noise-free linearisation point: the commanded controls, or the applied
/// ones), `informative` the `K + 1` measurements' flags (`NY` each, flat). Returns the
/// bound's covariance at every time `0..=K`, after that time's measurement.
pub fn posterior_cramer_rao<F, H, const NX: usize, const NU: usize>(
    model: &F,
    sensor: &H,
    truth: &[[f64; NX]],
    controls: &[[f64; NU]],
    informative: &[bool],
    noise: &TrueNoise<NX, NU>,
    prior: SMatrix<f64, NX, NX>,
) -> Result<Vec<SMatrix<f64, NX, NX>>, LimitError>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    let ny = sensor.outputs();
    let expect = |name, expected, got| {
        if expected == got {
            Ok(())
        } else {
            Err(LimitError::Length {
                name,
                expected,
                got,
            })
        }
    };
    expect("controls", truth.len().saturating_sub(1), controls.len())?;
    expect("informative", truth.len() * ny, informative.len())?;
    expect("sensor_variance", ny, noise.sensor.len())?;
    let mut bound = CramerRao::new(prior);
    let mut out = Vec::with_capacity(truth.len());
    for (k, x) in truth.iter().enumerate() {
        if k > 0 {
            let (_, a, b) = step_jacobians(model, &truth[k - 1], &controls[k - 1]);
            bound.predict(&a, &(b * noise.actuator * b.transpose() + noise.additive))?;
        }
        let h = measurement_jacobian(sensor, x);
        bound.update(&h, &noise.sensor, &informative[k * ny..(k + 1) * ny])?;
        out.push(*bound.covariance());
    }
    Ok(out)
}

/// `dh/dx` at `x` (`NY x NX`) by dual numbers.
fn measurement_jacobian<H: Measurement<NX>, const NX: usize>(
    sensor: &H,
    x: &[f64; NX],
) -> DMatrix<f64> {
    let xd: [DualSVec64<NX>; NX] =
        std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
    let h = crate::model::measure(sensor, &xd);
    DMatrix::from_fn(h.len(), NX, |r, c| {
        h[r].eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1)[c]
    })
}
