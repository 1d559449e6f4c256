use super::{lift, Measurement, Scalar};

/// A range-bearing sensor at the origin: `h(x) = [sqrt(px^2 + py^2), atan2(py, px)]`.
///
/// At zero range the bearing has no value and the range has no derivative. Within
/// [`RangeBearing::min_range`] of the sensor the range is replaced by the C1 blend
/// `(r^2 + eps^2) / (2 eps)` (equal to `r` in value and slope at `r = eps`, finite slope at
/// the origin), the bearing is a constant without derivative, and
/// [`Measurement::informative`] reports the bearing as carrying no information, so an
/// estimator masks it instead of producing NaN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeBearing {
    /// Range below which the bearing is masked and the range derivative guarded, in metres.
    pub min_range: f64,
}

impl Default for RangeBearing {
    fn default() -> Self {
        Self { min_range: 1e-6 }
    }
}

impl Measurement<3, 2> for RangeBearing {
    #[inline]
    fn measure<S: Scalar>(&self, x: &[S; 3]) -> [S; 2] {
        let r2 = x[0] * x[0] + x[1] * x[1];
        let eps = self.min_range;
        if r2.re() >= eps * eps {
            [r2.sqrt(), x[1].atan2(x[0])]
        } else {
            let range = (r2 + lift::<S>(eps * eps)) * (0.5 / eps);
            [range, lift(x[1].re().atan2(x[0].re()))]
        }
    }

    fn angle_outputs(&self) -> [bool; 2] {
        [false, true]
    }

    fn informative(&self, x: &[f64; 3]) -> [bool; 2] {
        let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
        [true, r >= self.min_range]
    }
}
