use crate::model::{lift, Measurement, OutputSink, Scalar};
use nalgebra::{SMatrix, SVector};

/// Range and bearing to each of K known landmarks: for landmark `l`,
/// `h_l(x) = [sqrt(dx^2 + dy^2), atan2(dy, dx)]` with `(dx, dy) = (px - l_x, py - l_y)`,
/// where `px`, `py` are the state components at [`RangeBearing::position`] (the model's
/// planar pose). The seed's sensor ([`RangeBearing::default`]) is one landmark at the
/// origin, with the state `[px, py, ...]`.
///
/// At zero range the bearing has no value and the range has no derivative. Within
/// [`RangeBearing::min_range`] of a landmark the range is replaced by the C1 blend
/// `(r^2 + eps^2) / (2 eps)` (equal to `r` in value and slope at `r = eps`, finite slope at
/// the landmark), the bearing is a constant without derivative, and
/// a measured range below [`RangeBearing::mask_range`] makes [`Measurement::informative`]
/// report the bearing as carrying no information, so an estimator masks it instead of
/// producing NaN or trusting a direction that noise alone decides.
///
/// Outputs, per landmark in order: `range`, `bearing` for one landmark, `range_<l>`,
/// `bearing_<l>` for several (`l` from 0).
#[derive(Debug, Clone, PartialEq)]
pub struct RangeBearing {
    /// Range below which the model's range derivative is guarded, in metres.
    pub min_range: f64,
    /// Measured range below which the bearing is masked, in metres.
    pub mask_range: f64,
    /// The landmarks' positions `[x, y]`, m (at least one).
    pub landmarks: Vec<[f64; 2]>,
    /// The state indices of the planar position `[px, py]`.
    pub position: [usize; 2],
}

impl Default for RangeBearing {
    fn default() -> Self {
        Self {
            min_range: 1e-6,
            mask_range: 1e-2,
            landmarks: vec![[0.0, 0.0]],
            position: [0, 1],
        }
    }
}

impl RangeBearing {
    /// The sensor for `landmarks`, reading the position at state indices `position`, with
    /// the default guards.
    pub fn new(landmarks: Vec<[f64; 2]>, position: [usize; 2]) -> Self {
        Self {
            landmarks,
            position,
            ..Self::default()
        }
    }

    fn suffix(&self, l: usize) -> String {
        if self.landmarks.len() == 1 {
            String::new()
        } else {
            format!("_{l}")
        }
    }
}

impl<const NX: usize> Measurement<NX> for RangeBearing {
    fn outputs(&self) -> usize {
        2 * self.landmarks.len()
    }

    #[inline]
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        let [ix, iy] = self.position;
        let eps = self.min_range;
        for (l, m) in self.landmarks.iter().enumerate() {
            let dx = x[ix] - m[0];
            let dy = x[iy] - m[1];
            let r2 = dx * dx + dy * dy;
            if r2.re() >= eps * eps {
                y[2 * l] = r2.sqrt();
                y[2 * l + 1] = dy.atan2(dx);
            } else {
                y[2 * l] = (r2 + lift::<S>(eps * eps)) * (0.5 / eps);
                y[2 * l + 1] = lift(dy.re().atan2(dx.re()));
            }
        }
    }

    fn simulate_into(&self, x: &[f64; NX], y: &mut [f64]) {
        // The exact range: the smoothing near zero range is a solver guard, not physics.
        let [ix, iy] = self.position;
        for (l, m) in self.landmarks.iter().enumerate() {
            let (dx, dy) = (x[ix] - m[0], x[iy] - m[1]);
            y[2 * l] = dx.hypot(dy);
            y[2 * l + 1] = dy.atan2(dx);
        }
    }

    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        let [ix, iy] = self.position;
        let eps = self.min_range;
        for (l, m) in self.landmarks.iter().enumerate() {
            let (px, py) = (x[ix] - m[0], x[iy] - m[1]);
            let r2 = px * px + py * py;
            let mut gr = SVector::<f64, NX>::zeros();
            let mut hr = SMatrix::<f64, NX, NX>::zeros();
            if r2 < eps * eps {
                gr[ix] = px / eps;
                gr[iy] = py / eps;
                hr[(ix, ix)] = 1.0 / eps;
                hr[(iy, iy)] = 1.0 / eps;
                sink(2 * l, (r2 + eps * eps) * (0.5 / eps), &gr, &hr);
                sink(
                    2 * l + 1,
                    py.atan2(px),
                    &SVector::zeros(),
                    &SMatrix::zeros(),
                );
                continue;
            }
            let r = r2.sqrt();
            let r3 = r2 * r;
            let r4 = r2 * r2;
            gr[ix] = px / r;
            gr[iy] = py / r;
            hr[(ix, ix)] = py * py / r3;
            hr[(iy, iy)] = px * px / r3;
            hr[(ix, iy)] = -px * py / r3;
            hr[(iy, ix)] = hr[(ix, iy)];
            sink(2 * l, r, &gr, &hr);
            let mut gb = SVector::<f64, NX>::zeros();
            gb[ix] = -py / r2;
            gb[iy] = px / r2;
            let mut hb = SMatrix::<f64, NX, NX>::zeros();
            hb[(ix, ix)] = 2.0 * px * py / r4;
            hb[(iy, iy)] = -hb[(ix, ix)];
            hb[(ix, iy)] = (py * py - px * px) / r4;
            hb[(iy, ix)] = hb[(ix, iy)];
            sink(2 * l + 1, py.atan2(px), &gb, &hb);
        }
        true
    }

    fn angle_outputs(&self, out: &mut [bool]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = i % 2 == 1;
        }
    }

    fn output_names(&self) -> Vec<String> {
        (0..self.landmarks.len())
            .flat_map(|l| {
                let s = self.suffix(l);
                [format!("range{s}"), format!("bearing{s}")]
            })
            .collect()
    }

    fn noise_names(&self) -> Vec<String> {
        // The seed's noise file columns are `dr`, `dalpha`.
        (0..self.landmarks.len())
            .flat_map(|l| {
                let s = self.suffix(l);
                [format!("dr{s}"), format!("dalpha{s}")]
            })
            .collect()
    }

    fn informative(&self, y: &[f64], out: &mut [bool]) {
        for l in 0..self.landmarks.len() {
            let (r, b) = (y[2 * l], y[2 * l + 1]);
            out[2 * l] = true;
            out[2 * l + 1] = r.is_finite() && b.is_finite() && r >= self.mask_range;
        }
    }

    fn position_hint(&self, y: &[f64], informative: &[bool]) -> Option<[f64; 2]> {
        // The first landmark whose bearing counts places the robot.
        (0..self.landmarks.len()).find_map(|l| {
            if !informative[2 * l + 1] {
                return None;
            }
            let (r, b) = (y[2 * l], y[2 * l + 1]);
            let m = self.landmarks[l];
            Some([m[0] + r * b.cos(), m[1] + r * b.sin()])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::measure;
    use num_dual::DualSVec64;

    fn seed() -> RangeBearing {
        RangeBearing::default()
    }

    #[test]
    fn bearing_is_defined_everywhere_and_wraps_behind_the_sensor() {
        let s = seed();
        let y = measure(&s, &[-1.0, 1e-12, 0.0]);
        assert!((y[1] - std::f64::consts::PI).abs() < 1e-9);
        let y = measure(&s, &[-1.0, -1e-12, 0.0]);
        assert!((y[1] + std::f64::consts::PI).abs() < 1e-9);
        let y: Vec<f64> = measure(&s, &[0.0, 0.0, 0.0]);
        assert!(y.iter().all(|v| v.is_finite()));
        assert!(y[0].abs() < 1e-6);
    }

    #[test]
    fn derivatives_are_finite_at_the_origin() {
        let s = seed();
        let x: [DualSVec64<3>; 3] =
            std::array::from_fn(|i| DualSVec64::<3>::from_re(0.0).derivative(i));
        let y = measure(&s, &x);
        for yi in y {
            let g = yi.eps.unwrap_generic(nalgebra::Const::<3>, nalgebra::U1);
            assert!(g.iter().all(|v| v.is_finite()));
        }
    }

    fn check_against_ad<const NX: usize>(s: &RangeBearing, x: [f64; NX]) {
        use num_dual::HyperDualSVec64;
        let ny = Measurement::<NX>::outputs(s);
        let mut seen = vec![false; ny];
        let xd: [HyperDualSVec64<NX, NX>; NX] = std::array::from_fn(|i| {
            HyperDualSVec64::<NX, NX>::from_re(x[i])
                .derivative1(i)
                .derivative2(i)
        });
        let y = measure(s, &xd);
        let mut sink = |o: usize, h: f64, grad: &SVector<f64, NX>, hess: &SMatrix<f64, NX, NX>| {
            seen[o] = true;
            assert!((h - y[o].re).abs() < 1e-14, "{x:?} output {o}");
            let g = y[o]
                .eps1
                .unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
            let hh = y[o]
                .eps1eps2
                .unwrap_generic(nalgebra::Const::<NX>, nalgebra::Const::<NX>);
            assert!(
                (grad - g).amax() < 1e-9 * (1.0 + g.amax()),
                "{x:?} output {o}"
            );
            assert!(
                (hess - hh).amax() < 1e-9 * (1.0 + hh.amax()),
                "{x:?} output {o}"
            );
        };
        assert!(s.measure_derivatives(&x, &mut sink));
        assert!(seen.iter().all(|&v| v), "every output reported");
    }

    #[test]
    fn hand_written_derivatives_match_automatic_differentiation() {
        for x in [
            [1.0, 2.0, 0.3],
            [-1.5, 0.2, -2.0],
            [-0.3, -0.7, 1.0],
            [1e-8, -2e-8, 0.0],
        ] {
            check_against_ad(&seed(), x);
        }
        // Several landmarks, the position at other state indices.
        let s = RangeBearing::new(vec![[1.0, -2.0], [0.5, 0.5], [3.0, 3.0]], [1, 3]);
        for x in [
            [9.0, 1.3, 7.0, 2.0, 0.1],
            [0.0, 0.5 + 1e-8, 0.0, 0.5, 0.0],
            [0.0, -1.0, 0.0, -4.0, 0.0],
        ] {
            check_against_ad(&s, x);
        }
    }

    #[test]
    fn several_landmarks_measure_each_and_invert_to_the_position() {
        let s = RangeBearing::new(vec![[1.0, 0.0], [0.0, 2.0]], [0, 1]);
        let x = [1.0, 1.0, 0.0];
        let y: Vec<f64> = measure(&s, &x);
        assert!((y[0] - 1.0).abs() < 1e-15 && (y[1] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((y[2] - 2f64.sqrt()).abs() < 1e-15);
        assert!((y[3] + std::f64::consts::FRAC_PI_4).abs() < 1e-15);
        assert_eq!(
            Measurement::<3>::output_names(&s),
            ["range_0", "bearing_0", "range_1", "bearing_1"]
        );
        assert_eq!(
            Measurement::<3>::noise_names(&s),
            ["dr_0", "dalpha_0", "dr_1", "dalpha_1"]
        );
        let p = Measurement::<3>::position_hint(&s, &y, &[true, false, true, true]).unwrap();
        assert!(
            (p[0] - 1.0).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn the_simulated_range_is_exact_near_the_landmark() {
        let s = seed();
        let mut y = [0.0; 2];
        Measurement::<3>::simulate_into(&s, &[3e-7, 4e-7, 0.0], &mut y);
        assert_eq!(y[0], 5e-7);
        let guarded = measure(&s, &[3e-7, 4e-7, 0.0]);
        assert!(guarded[0] > 5e-7);
    }

    #[test]
    fn bearing_is_masked_at_small_measured_range() {
        let s = seed();
        let flags = |y: [f64; 2]| crate::model::informative::<_, 3>(&s, &y);
        assert_eq!(flags([0.0, 0.0]), [true, false]);
        assert_eq!(flags([0.005, 1.0]), [true, false]);
        assert_eq!(flags([0.5, 1.0]), [true, true]);
        assert_eq!(flags([f64::NAN, 1.0]), [true, false]);
    }
}
