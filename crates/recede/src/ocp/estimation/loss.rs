//! Per-channel measurement losses: the quadratic (Gaussian) one and the robust pseudo-Huber.

use crate::model::{lift, Scalar};

/// How the weighted squared residual `z = w r^2` of one sensor channel enters the cost.
///
/// Both losses are smooth, so the interior-point method keeps exact Hessians.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Loss {
    /// `rho(z) = z`: Gaussian noise (the seed's).
    #[default]
    Quadratic,
    /// The pseudo-Huber loss `rho(z) = 2 delta^2 (sqrt(1 + z / delta^2) - 1)`: equal to `z`
    /// to second order for small residuals, growing like `2 delta sqrt(z)` (linearly in the
    /// residual) beyond `sqrt(z) ~ delta`, so a single outlier cannot dominate the window.
    /// `delta > 0` is the threshold in standardised units (`sqrt(w) |r|`, one standard
    /// deviation under the `inverse_covariance` weighting).
    PseudoHuber {
        /// The threshold, `> 0` and finite.
        delta: f64,
    },
}

impl Loss {
    /// Whether the loss is usable: a pseudo-Huber threshold must be finite and positive.
    pub fn is_valid(&self) -> bool {
        match *self {
            Loss::Quadratic => true,
            Loss::PseudoHuber { delta } => delta.is_finite() && delta > 0.0,
        }
    }

    /// `rho(z)` for any scalar type.
    #[inline]
    pub fn value<S: Scalar>(&self, z: S) -> S {
        match *self {
            Loss::Quadratic => z,
            Loss::PseudoHuber { delta } => {
                let d2 = delta * delta;
                ((z / d2 + lift::<S>(1.0)).sqrt() - lift::<S>(1.0)) * (2.0 * d2)
            }
        }
    }

    /// `rho(z)`, `rho'(z)` and `rho''(z)` at a plain number `z >= 0`.
    #[inline]
    pub fn derivatives(&self, z: f64) -> (f64, f64, f64) {
        match *self {
            Loss::Quadratic => (z, 1.0, 0.0),
            Loss::PseudoHuber { delta } => {
                let d2 = delta * delta;
                let s = (1.0 + z / d2).sqrt();
                (2.0 * d2 * (s - 1.0), 1.0 / s, -0.5 / (d2 * s * s * s))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pseudo_huber_is_quadratic_near_zero_and_linear_far_out() {
        let l = Loss::PseudoHuber { delta: 2.0 };
        let (v, d1, _) = l.derivatives(1e-6);
        assert!((v - 1e-6).abs() < 1e-12 && (d1 - 1.0).abs() < 1e-6);
        // Far out: rho(r^2) ~ 2 delta |r| - 2 delta^2.
        let r: f64 = 1e4;
        assert!((l.value(r * r) - (2.0 * 2.0 * r - 8.0)).abs() < 1e-2);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let l = Loss::PseudoHuber { delta: 0.7 };
        let z = 1.3;
        let h = 1e-5;
        let (v, d1, d2) = l.derivatives(z);
        assert_eq!(v, l.value(z));
        assert!((d1 - (l.value(z + h) - l.value(z - h)) / (2.0 * h)).abs() < 1e-8);
        let (_, p, _) = l.derivatives(z + h);
        let (_, m, _) = l.derivatives(z - h);
        assert!((d2 - (p - m) / (2.0 * h)).abs() < 1e-8);
        assert!(!Loss::PseudoHuber { delta: 0.0 }.is_valid());
        assert!(Loss::Quadratic.is_valid());
    }
}
