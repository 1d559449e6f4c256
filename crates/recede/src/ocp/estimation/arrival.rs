//! The arrival cost: a Gaussian prior `|x_0 - mean|^2_{P^-1}` on the window's first state,
//! and the EKF covariance recursion that carries `P` forward as the window slides.

use nalgebra::SMatrix;

/// A dense arrival cost `(x_0 - mean)' weight (x_0 - mean)` (angle components of the
/// difference wrapped); `weight = P^-1` is symmetric positive definite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrival<const NX: usize> {
    /// The prior mean.
    pub mean: [f64; NX],
    /// The weight `P^-1`.
    pub weight: SMatrix<f64, NX, NX>,
}

impl<const NX: usize> Arrival<NX> {
    /// The arrival cost of a prior with covariance `covariance`; `None` when it is not
    /// symmetric positive definite (or not finite).
    pub fn from_covariance(mean: [f64; NX], covariance: &SMatrix<f64, NX, NX>) -> Option<Self> {
        Some(Self {
            mean,
            weight: spd_inverse(covariance)?,
        })
    }
}

/// The inverse of a symmetric positive definite matrix (symmetrised first), or `None`.
pub fn spd_inverse<const N: usize>(m: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let sym = (m + m.transpose()) * 0.5;
    let inv = sym.cholesky()?.inverse();
    let inv = (inv + inv.transpose()) * 0.5;
    inv.iter().all(|v| v.is_finite()).then_some(inv)
}

/// One step of the EKF covariance recursion in information form, the "filtering" update of
/// the arrival cost (Rao, Rawlings & Mayne 2003):
///
/// ```text
/// P0+ = (P0^-1 + H' R^-1 H)^-1          (the first measurement of the window, absorbed)
/// P1  = A P0+ A' + Qx                    (predicted to the next state)
/// ```
///
/// `weight = P0^-1`, `information = H' R^-1 H` (masked channels left out), `A = dF/dx`
/// and `qx` the process-noise covariance as it reaches the state (`G Q G'`), all at the
/// estimator's own solution. Returns `P1`, or `None` when a matrix is singular.
pub fn filtering_step<const NX: usize>(
    weight: &SMatrix<f64, NX, NX>,
    information: &SMatrix<f64, NX, NX>,
    a: &SMatrix<f64, NX, NX>,
    qx: &SMatrix<f64, NX, NX>,
) -> Option<SMatrix<f64, NX, NX>> {
    let posterior = spd_inverse(&(weight + information))?;
    let p1 = a * posterior * a.transpose() + qx;
    let p1 = (p1 + p1.transpose()) * 0.5;
    p1.iter().all(|v| v.is_finite()).then_some(p1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn filtering_step_is_the_kalman_covariance_recursion() {
        // Covariance form: P+ = P - P H' (H P H' + R)^-1 H P, then A P+ A' + Q.
        let p = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        let h = nalgebra::Matrix1x2::new(1.0, 0.5);
        let r = 0.2;
        let a = Matrix2::new(1.0, 0.1, 0.0, 0.9);
        let q = Matrix2::new(0.01, 0.0, 0.0, 0.02);
        let s = (h * p * h.transpose())[(0, 0)] + r;
        let post = p - p * h.transpose() * h * p / s;
        let expected = a * post * a.transpose() + q;
        let info = h.transpose() * h / r;
        let got = filtering_step(&spd_inverse(&p).unwrap(), &info, &a, &q).unwrap();
        assert!((got - expected).amax() < 1e-12, "{got} vs {expected}");
        assert!(spd_inverse(&Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_none());
    }
}
