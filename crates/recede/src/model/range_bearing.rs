use super::{lift, Measurement, MeasurementDerivatives, Scalar};
use nalgebra::{SMatrix, SVector};

/// A range-bearing sensor at the origin: `h(x) = [sqrt(px^2 + py^2), atan2(py, px)]`.
///
/// At zero range the bearing has no value and the range has no derivative. Within
/// [`RangeBearing::min_range`] of the sensor the range is replaced by the C1 blend
/// `(r^2 + eps^2) / (2 eps)` (equal to `r` in value and slope at `r = eps`, finite slope at
/// the origin), the bearing is a constant without derivative, and
/// a measured range below [`RangeBearing::mask_range`] makes [`Measurement::informative`]
/// report the bearing as carrying no information, so an estimator masks it instead of
/// producing NaN or trusting a direction that noise alone decides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeBearing {
    /// Range below which the model's range derivative is guarded, in metres.
    pub min_range: f64,
    /// Measured range below which the bearing is masked, in metres.
    pub mask_range: f64,
}

impl Default for RangeBearing {
    fn default() -> Self {
        Self {
            min_range: 1e-6,
            mask_range: 1e-2,
        }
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

    fn measure_derivatives(&self, x: &[f64; 3]) -> Option<MeasurementDerivatives<3, 2>> {
        let (px, py) = (x[0], x[1]);
        let r2 = px * px + py * py;
        let eps = self.min_range;
        if r2 < eps * eps {
            let mut hr = SMatrix::<f64, 3, 3>::zeros();
            hr[(0, 0)] = 1.0 / eps;
            hr[(1, 1)] = 1.0 / eps;
            return Some(MeasurementDerivatives {
                h: [(r2 + eps * eps) * (0.5 / eps), py.atan2(px)],
                gradient: [
                    SVector::<f64, 3>::new(px / eps, py / eps, 0.0),
                    SVector::zeros(),
                ],
                hessian: [hr, SMatrix::zeros()],
            });
        }
        let r = r2.sqrt();
        let r3 = r2 * r;
        let r4 = r2 * r2;
        let mut hr = SMatrix::<f64, 3, 3>::zeros();
        hr[(0, 0)] = py * py / r3;
        hr[(1, 1)] = px * px / r3;
        hr[(0, 1)] = -px * py / r3;
        hr[(1, 0)] = hr[(0, 1)];
        let mut hb = SMatrix::<f64, 3, 3>::zeros();
        hb[(0, 0)] = 2.0 * px * py / r4;
        hb[(1, 1)] = -hb[(0, 0)];
        hb[(0, 1)] = (py * py - px * px) / r4;
        hb[(1, 0)] = hb[(0, 1)];
        Some(MeasurementDerivatives {
            h: [r, py.atan2(px)],
            gradient: [
                SVector::<f64, 3>::new(px / r, py / r, 0.0),
                SVector::<f64, 3>::new(-py / r2, px / r2, 0.0),
            ],
            hessian: [hr, hb],
        })
    }

    fn angle_outputs(&self) -> [bool; 2] {
        [false, true]
    }

    fn output_names(&self) -> Vec<String> {
        ["range", "bearing"].map(String::from).to_vec()
    }

    fn informative(&self, y: &[f64; 2]) -> [bool; 2] {
        [
            true,
            y[0].is_finite() && y[1].is_finite() && y[0] >= self.mask_range,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::DualSVec64;

    #[test]
    fn bearing_is_defined_everywhere_and_wraps_behind_the_sensor() {
        let s = RangeBearing::default();
        let y = s.measure(&[-1.0, 1e-12, 0.0]);
        assert!((y[1] - std::f64::consts::PI).abs() < 1e-9);
        let y = s.measure(&[-1.0, -1e-12, 0.0]);
        assert!((y[1] + std::f64::consts::PI).abs() < 1e-9);
        let y: [f64; 2] = s.measure(&[0.0, 0.0, 0.0]);
        assert!(y.iter().all(|v| v.is_finite()));
        assert!(y[0].abs() < 1e-6);
    }

    #[test]
    fn derivatives_are_finite_at_the_origin() {
        let s = RangeBearing::default();
        let x: [DualSVec64<3>; 3] =
            std::array::from_fn(|i| DualSVec64::<3>::from_re(0.0).derivative(i));
        let y = s.measure(&x);
        for yi in y {
            let g = yi.eps.unwrap_generic(nalgebra::Const::<3>, nalgebra::U1);
            assert!(g.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn hand_written_derivatives_match_automatic_differentiation() {
        use num_dual::HyperDualSVec64;
        let s = RangeBearing::default();
        for x in [
            [1.0, 2.0, 0.3],
            [-1.5, 0.2, -2.0],
            [-0.3, -0.7, 1.0],
            [1e-8, -2e-8, 0.0],
        ] {
            let d = s.measure_derivatives(&x).unwrap();
            let xd: [HyperDualSVec64<3, 3>; 3] = std::array::from_fn(|i| {
                HyperDualSVec64::<3, 3>::from_re(x[i])
                    .derivative1(i)
                    .derivative2(i)
            });
            let y = s.measure(&xd);
            for o in 0..2 {
                assert!((d.h[o] - y[o].re).abs() < 1e-14, "{x:?} output {o}");
                let g = y[o].eps1.unwrap_generic(nalgebra::Const::<3>, nalgebra::U1);
                let h = y[o]
                    .eps1eps2
                    .unwrap_generic(nalgebra::Const::<3>, nalgebra::Const::<3>);
                assert!(
                    (d.gradient[o] - g).amax() < 1e-9 * (1.0 + g.amax()),
                    "{x:?} output {o}"
                );
                assert!(
                    (d.hessian[o] - h).amax() < 1e-9 * (1.0 + h.amax()),
                    "{x:?} output {o}"
                );
            }
        }
    }

    #[test]
    fn bearing_is_masked_at_small_measured_range() {
        let s = RangeBearing::default();
        assert_eq!(s.informative(&[0.0, 0.0]), [true, false]);
        assert_eq!(s.informative(&[0.005, 1.0]), [true, false]);
        assert_eq!(s.informative(&[0.5, 1.0]), [true, true]);
        assert_eq!(s.informative(&[f64::NAN, 1.0]), [true, false]);
    }
}
