//! An extended Kalman filter over any [`Dynamics`](crate::model::Dynamics) and
//! [`Measurement`]: the baseline the MHE is compared against.
//!
//! The filter linearises the discretised model `x+ = F(x, u)` and the sensor `y = h(x)` at
//! the current estimate, with exact Jacobians from num-dual's dual numbers (the model is
//! written once, generically, as for the MPC and the MHE):
//!
//! - **predict** with the commanded control `u`:
//!   `x <- F(x, u)`, `P <- A P A' + B diag(actuator_std^2) B'` where `A = dF/dx` and
//!   `B = dF/du`: the actuator noise, added to the commanded control, enters through the
//!   control Jacobian; an additive process-noise covariance `Q` on the state
//!   ([`ExtendedKalman::set_process_noise`], zero by default) is added as well;
//! - **update** with a measurement `y`: the innovation `e = y - h(x)` (angle outputs, see
//!   [`Measurement::angle_outputs`], wrapped to (-pi, pi]), `S = H P H' + R` with
//!   `R = diag(sensor_std^2)`, the gain `K = P H' S^-1`, `x <- x + K e`, and the covariance in
//!   Joseph form `P <- (I - K H) P (I - K H)' + K R K'`, which stays symmetric and positive
//!   semidefinite in floating point. Outputs that [`Measurement::informative`] flags (the
//!   bearing at zero range) or that are not finite are skipped: they change neither the state
//!   nor the covariance.
//!
//! The state is not wrapped: an angle state keeps the value the model propagates, like the
//! ground truth of the simulation. Trouble (a non-finite number, an innovation covariance that
//! is not positive definite) is an [`EkfError`] and leaves the filter as it was.
//!
//! The filter takes any discrete model ([`StepModel`]): [`Ekf`] names the common case of
//! continuous dynamics discretised ([`Discretized`]), [`ExtendedKalman`] the general one.
//!
//! On a linear model the filter is the Kalman filter:
//!
//! ```
//! use recede::ekf::Ekf;
//! use recede::model::{Discretized, Dynamics, Integrator, Measurement, Scalar};
//!
//! /// A double integrator driven by an acceleration.
//! struct DoubleIntegrator;
//! impl Dynamics<2, 1> for DoubleIntegrator {
//!     fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
//!         [x[1], u[0]]
//!     }
//! }
//! /// The position, measured directly.
//! struct Position;
//! impl Measurement<2> for Position {
//!     fn outputs(&self) -> usize {
//!         1
//!     }
//!     fn measure_into<S: Scalar>(&self, x: &[S; 2], y: &mut [S]) {
//!         y[0] = x[0];
//!     }
//! }
//!
//! let model = Discretized::new(DoubleIntegrator, 0.1, Integrator::Euler);
//! let mut ekf = Ekf::new(model, Position, [0.0, 0.0], [1.0, 1.0], [0.1], &[0.05]).unwrap();
//! ekf.predict(&[1.0]).unwrap();
//! ekf.update(&[0.02]).unwrap();
//! assert!(ekf.state()[0] > 0.0 && ekf.covariance()[(0, 0)] < 1.0);
//! ```

use crate::model::{
    angle_outputs, informative, measure, step_jacobians, wrap_angle, Discretized, Measurement,
    StepModel,
};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use num_dual::DualSVec64;

/// The seed's EKF: the unicycle seen by the range-bearing sensor at the origin.
pub type SeedEkf = Ekf<crate::model::Unicycle, crate::model::RangeBearing, 3, 2>;

/// Why an EKF step was refused; the filter is left unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EkfError {
    /// A vector has the wrong number of entries (`sensor_std` or a measurement against the
    /// sensor's outputs).
    #[error("{name}: expected {expected} entries, got {got}")]
    Length {
        /// Which vector.
        name: &'static str,
        /// The entries it must have.
        expected: usize,
        /// The entries it has.
        got: usize,
    },
    /// A noise standard deviation or a prior variance is negative, NaN or infinite.
    #[error("{name}[{index}]: must be finite and not negative, got {value}")]
    InvalidNoise {
        /// Which setting (`actuator_std`, `sensor_std`, `prior_variance`).
        name: &'static str,
        /// The component.
        index: usize,
        /// The rejected value.
        value: f64,
    },
    /// A control, a measurement (of an informative output), a model value or a Jacobian
    /// was NaN or infinite, or the result would have been.
    #[error("non-finite number in the {0}")]
    NonFinite(&'static str),
    /// The innovation covariance `H P H' + R` is not positive definite.
    #[error("the innovation covariance is not positive definite")]
    SingularInnovation,
}

/// What one measurement update did.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfUpdate {
    /// The innovation `y - h(x)` at the predicted state (angle outputs wrapped; zero for a
    /// skipped output), one entry per sensor output.
    pub innovation: Vec<f64>,
    /// Which outputs were used (the others were masked or not finite).
    pub used: Vec<bool>,
}

/// An extended Kalman filter for a discrete model `F` with `NX` states and `NU` controls
/// and a sensor with `NY` outputs (known at run time).
#[derive(Debug, Clone)]
pub struct ExtendedKalman<F, H, const NX: usize, const NU: usize> {
    model: F,
    sensor: H,
    x: [f64; NX],
    p: SMatrix<f64, NX, NX>,
    actuator_var: [f64; NU],
    process_noise: SMatrix<f64, NX, NX>,
    sensor_var: Vec<f64>,
    output_angles: Vec<bool>,
}

fn variances(name: &'static str, std: &[f64]) -> Result<Vec<f64>, EkfError> {
    for (index, &value) in std.iter().enumerate() {
        if !value.is_finite() || value < 0.0 {
            return Err(EkfError::InvalidNoise { name, index, value });
        }
    }
    Ok(std.iter().map(|s| s * s).collect())
}

fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

/// The EKF over continuous dynamics `M` discretised.
pub type Ekf<M, H, const NX: usize, const NU: usize> = ExtendedKalman<Discretized<M>, H, NX, NU>;

impl<F, H, const NX: usize, const NU: usize> ExtendedKalman<F, H, NX, NU>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    /// A filter starting at `x0` with the diagonal covariance `prior_variance`, with
    /// actuator noise of standard deviation `actuator_std` on each control and sensor noise
    /// of standard deviation `sensor_std` on each output (all finite and `>= 0`).
    pub fn new(
        model: F,
        sensor: H,
        x0: [f64; NX],
        prior_variance: [f64; NX],
        actuator_std: [f64; NU],
        sensor_std: &[f64],
    ) -> Result<Self, EkfError> {
        let ny = sensor.outputs();
        if sensor_std.len() != ny {
            return Err(EkfError::Length {
                name: "sensor_std",
                expected: ny,
                got: sensor_std.len(),
            });
        }
        for (index, &value) in prior_variance.iter().enumerate() {
            if !value.is_finite() || value < 0.0 {
                return Err(EkfError::InvalidNoise {
                    name: "prior_variance",
                    index,
                    value,
                });
            }
        }
        if x0.iter().any(|v| !v.is_finite()) {
            return Err(EkfError::NonFinite("initial state"));
        }
        let a = variances("actuator_std", &actuator_std)?;
        let actuator_var = std::array::from_fn(|i| a[i]);
        let sensor_var = variances("sensor_std", sensor_std)?;
        let output_angles = angle_outputs(&sensor);
        Ok(Self {
            model,
            sensor,
            x: x0,
            p: SMatrix::from_diagonal(&SVector::from(prior_variance)),
            actuator_var,
            process_noise: SMatrix::zeros(),
            sensor_var,
            output_angles,
        })
    }

    /// The current state estimate.
    pub fn state(&self) -> [f64; NX] {
        self.x
    }

    /// The current error covariance.
    pub fn covariance(&self) -> &SMatrix<f64, NX, NX> {
        &self.p
    }

    /// The discrete model.
    pub fn model(&self) -> &F {
        &self.model
    }

    /// The additive process-noise covariance `Q` on the state (zero unless set).
    pub fn process_noise(&self) -> &SMatrix<f64, NX, NX> {
        &self.process_noise
    }

    /// Sets the additive process-noise covariance `Q` (`x+ = F(x, u) + w`, `w ~ N(0, Q)`),
    /// added at every prediction beside the actuator noise. It must be finite, symmetric
    /// and positive semidefinite; otherwise it is refused and the filter is unchanged.
    pub fn set_process_noise(&mut self, q: SMatrix<f64, NX, NX>) -> Result<(), EkfError> {
        if !all_finite(&q) {
            return Err(EkfError::NonFinite("process noise"));
        }
        let sym = (q + q.transpose()) * 0.5;
        let scale = q.amax().max(f64::MIN_POSITIVE);
        let asym = (q - q.transpose()).amax();
        let min_eig = DMatrix::<f64>::from_iterator(NX, NX, sym.iter().copied())
            .symmetric_eigenvalues()
            .min();
        if asym > 1e-12 * scale || min_eig < -1e-12 * scale {
            return Err(EkfError::InvalidNoise {
                name: "process_noise",
                index: 0,
                value: if asym > 1e-12 * scale { asym } else { min_eig },
            });
        }
        self.process_noise = sym;
        Ok(())
    }

    /// The sensor model.
    pub fn sensor(&self) -> &H {
        &self.sensor
    }

    /// The diagonal of the actuator noise covariance.
    pub fn actuator_variance(&self) -> [f64; NU] {
        self.actuator_var
    }

    /// The diagonal of the measurement noise covariance `R`.
    pub fn sensor_variance(&self) -> &[f64] {
        &self.sensor_var
    }

    /// Replaces the state and its covariance (e.g. while the ground truth is known).
    /// Non-finite input is refused.
    pub fn reset(
        &mut self,
        x: [f64; NX],
        covariance: SMatrix<f64, NX, NX>,
    ) -> Result<(), EkfError> {
        if x.iter().any(|v| !v.is_finite()) || !all_finite(&covariance) {
            return Err(EkfError::NonFinite("reset state or covariance"));
        }
        self.x = x;
        self.p = (covariance + covariance.transpose()) * 0.5;
        Ok(())
    }

    /// The state Jacobian `A = dF/dx` and control Jacobian `B = dF/du` of the discrete
    /// model at `(x, u)`, and `F(x, u)` itself.
    pub fn model_jacobians(
        &self,
        x: &[f64; NX],
        u: &[f64; NU],
    ) -> ([f64; NX], SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        step_jacobians(&self.model, x, u)
    }

    /// The measurement `h(x)` and its Jacobian `dh/dx` (`NY` rows).
    pub fn measurement_jacobian(&self, x: &[f64; NX]) -> (Vec<f64>, DMatrix<f64>) {
        let xd: [DualSVec64<NX>; NX] =
            std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
        let h = measure(&self.sensor, &xd);
        let mut jac = DMatrix::<f64>::zeros(h.len(), NX);
        let mut value = vec![0.0; h.len()];
        for (i, hi) in h.iter().enumerate() {
            value[i] = hi.re;
            let row: SVector<f64, NX> = hi.eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
            for c in 0..NX {
                jac[(i, c)] = row[c];
            }
        }
        (value, jac)
    }

    /// The time update with the commanded control `u`:
    /// `x <- F(x, u)`, `P <- A P A' + B diag(actuator_std^2) B' + Q`.
    pub fn predict(&mut self, u: &[f64; NU]) -> Result<(), EkfError> {
        if u.iter().any(|v| !v.is_finite()) {
            return Err(EkfError::NonFinite("control"));
        }
        let (next, a, b) = self.model_jacobians(&self.x, u);
        if next.iter().any(|v| !v.is_finite()) || !all_finite(&a) || !all_finite(&b) {
            return Err(EkfError::NonFinite("model prediction"));
        }
        let qu = SMatrix::<f64, NU, NU>::from_diagonal(&SVector::from(self.actuator_var));
        let p = a * self.p * a.transpose() + b * qu * b.transpose() + self.process_noise;
        let p = (p + p.transpose()) * 0.5;
        if !all_finite(&p) {
            return Err(EkfError::NonFinite("predicted covariance"));
        }
        self.x = next;
        self.p = p;
        Ok(())
    }

    /// The measurement update with `y` (`NY` outputs); masked and non-finite outputs are
    /// skipped. With no usable output the filter is unchanged.
    pub fn update(&mut self, y: &[f64]) -> Result<EkfUpdate, EkfError> {
        let ny = self.sensor_var.len();
        if y.len() != ny {
            return Err(EkfError::Length {
                name: "measurement",
                expected: ny,
                got: y.len(),
            });
        }
        let flags = informative(&self.sensor, y);
        let used: Vec<bool> = (0..ny).map(|i| flags[i] && y[i].is_finite()).collect();
        let (h, jac) = self.measurement_jacobian(&self.x);
        let mut innovation = vec![0.0; ny];
        let mut hm = DMatrix::<f64>::zeros(ny, NX);
        let mut r = DMatrix::<f64>::identity(ny, ny);
        for i in 0..ny {
            if !used[i] {
                continue;
            }
            let e = y[i] - h[i];
            innovation[i] = if self.output_angles[i] {
                wrap_angle(e)
            } else {
                e
            };
            hm.set_row(i, &jac.row(i));
            r[(i, i)] = self.sensor_var[i];
        }
        if !used.iter().any(|&u| u) {
            return Ok(EkfUpdate { innovation, used });
        }
        if innovation.iter().any(|v| !v.is_finite()) || hm.iter().any(|v| !v.is_finite()) {
            return Err(EkfError::NonFinite("measurement model"));
        }
        let p = DMatrix::<f64>::from_iterator(NX, NX, self.p.iter().copied());
        let s = &hm * &p * hm.transpose() + &r;
        let s = (&s + s.transpose()) * 0.5;
        let chol = s.cholesky().ok_or(EkfError::SingularInnovation)?;
        // K = P H' S^-1, from S K' = H P (S and P symmetric).
        let k = chol.solve(&(&hm * &p)).transpose();
        let dx = &k * DVector::from_column_slice(&innovation);
        let ikh = DMatrix::<f64>::identity(NX, NX) - &k * &hm;
        // Skipped outputs have zero rows in H, hence zero columns in K: their placeholder
        // variance in R contributes nothing here.
        let pn = &ikh * &p * ikh.transpose() + &k * &r * k.transpose();
        let pn = (&pn + pn.transpose()) * 0.5;
        let x: [f64; NX] = std::array::from_fn(|i| self.x[i] + dx[i]);
        let p_new = SMatrix::<f64, NX, NX>::from_iterator(pn.iter().copied());
        if x.iter().any(|v| !v.is_finite()) || !all_finite(&p_new) {
            return Err(EkfError::NonFinite("updated state or covariance"));
        }
        self.x = x;
        self.p = p_new;
        Ok(EkfUpdate { innovation, used })
    }
}
