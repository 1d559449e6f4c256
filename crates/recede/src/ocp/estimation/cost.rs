//! The cost terms of the MHE problem: the model prediction in both noise forms, the
//! measurement terms with their losses and derivatives, the arrival cost and the
//! process-noise cost.

use super::{weighted_sq, MheProblem, NoiseForm, INLINE_OUTPUTS};
use crate::model::{lift, wrap_angle, Measurement, Scalar, StepModel};
use nalgebra::{SMatrix, SVector};
use num_dual::{DualSVec64, HyperDualSVec64};

use super::{spd_inverse, Loss};

impl<F, H, const NX: usize, const NU: usize, const NV: usize> MheProblem<F, H, NX, NU, NV>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    /// The model's prediction `F(x, u)` from stage `k`'s state with decision input `v`.
    #[inline]
    pub fn predict<S: Scalar>(&self, k: usize, x: &[S; NX], v: &[S; NV]) -> [S; NX] {
        if self.is_single_measurement() {
            return *x;
        }
        match self.form {
            NoiseForm::Actuator => {
                let u: [S; NU] = std::array::from_fn(|i| v[i]);
                self.model.step(x, &u)
            }
            NoiseForm::Additive => {
                let um = &self.controls[k];
                let u: [S; NU] = std::array::from_fn(|i| lift(um[i]));
                let mut next = self.model.step(x, &u);
                for i in 0..NX {
                    next[i] += v[i];
                }
                next
            }
        }
    }

    /// The Jacobian `dF/dx` at stage `k` and the process-noise covariance as it reaches
    /// the state (`B W^-1 B'` for the actuator form, `W^-1` for the additive one), at
    /// `(x, v)`: the ingredients of the propagated arrival cost.
    pub fn transition_covariance(
        &self,
        k: usize,
        x: &[f64; NX],
        v: &[f64; NV],
    ) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NX>) {
        let cov = noise_covariance(&self.input_weight, self.input_diagonal);
        match self.form {
            NoiseForm::Actuator => {
                let u: [f64; NU] = std::array::from_fn(|i| v[i]);
                let (_, a, b) = crate::model::step_jacobians(&self.model, x, &u);
                let bv: SMatrix<f64, NX, NV> = SMatrix::from_fn(|r, c| b[(r, c)]);
                (a, bv * cov * bv.transpose())
            }
            NoiseForm::Additive => {
                let (_, a, _) = crate::model::step_jacobians(&self.model, x, &self.controls[k]);
                let q: SMatrix<f64, NX, NX> = SMatrix::from_fn(|r, c| cov[(r, c)]);
                (a, q)
            }
        }
    }

    /// The Gaussian information `H' V H` of the measurement of stage `k` at `x` (masked
    /// channels left out, robust losses at their quadratic limit).
    pub fn measurement_information(&self, k: usize, x: &[f64; NX]) -> SMatrix<f64, NX, NX> {
        self.measurement_linearization(k, x).0
    }

    /// The Gaussian linearisation of the measurement of stage `k` at `x`: the information
    /// `H' V H` and the weighted residual `H' V (y - h(x))` (masked channels left out,
    /// angle residuals wrapped, robust losses at their quadratic limit).
    pub fn measurement_linearization(
        &self,
        k: usize,
        x: &[f64; NX],
    ) -> (SMatrix<f64, NX, NX>, SVector<f64, NX>) {
        let mut info = SMatrix::<f64, NX, NX>::zeros();
        let mut b = SVector::<f64, NX>::zeros();
        if !self.has_measurement(k) || k >= self.measurement_count() {
            return (info, b);
        }
        let xd: [DualSVec64<NX>; NX] =
            std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
        self.with_measurement(&xd, |hs| {
            for (i, &hi) in hs.iter().enumerate() {
                let wi = self.output_weight(k, i);
                if wi != 0.0 {
                    let ri = self.residual(k, i, hi);
                    // d r / dx = -H_i.
                    let j: SVector<f64, NX> =
                        ri.eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
                    info += j * j.transpose() * wi;
                    b -= j * (wi * ri.re);
                }
            }
        });
        (info, b)
    }

    /// The difference `a - b` of two states, angle components wrapped.
    pub fn state_difference(&self, a: &[f64; NX], b: &[f64; NX]) -> [f64; NX] {
        self.arrival_difference(a, b)
    }

    /// The weight of output `i` at stage `k` (zero when masked).
    #[inline]
    pub(super) fn output_weight(&self, k: usize, i: usize) -> f64 {
        if self.masks[k * self.ny + i] {
            self.measurement_weight[i]
        } else {
            0.0
        }
    }

    /// Calls `f` with `h(x)`, evaluated in a stack buffer for small sensors.
    #[inline]
    pub(super) fn with_measurement<S: Scalar, R>(
        &self,
        x: &[S; NX],
        f: impl FnOnce(&[S]) -> R,
    ) -> R {
        let ny = self.ny;
        if ny <= INLINE_OUTPUTS {
            let mut buf = [S::from(0.0); INLINE_OUTPUTS];
            self.sensor.measure_into(x, &mut buf[..ny]);
            f(&buf[..ny])
        } else {
            let mut buf = vec![S::from(0.0); ny];
            self.sensor.measure_into(x, &mut buf);
            f(&buf)
        }
    }

    /// The residual `y_k,i - h_i` (wrapped for angle outputs).
    #[inline]
    pub(super) fn residual<S: Scalar>(&self, k: usize, i: usize, h: S) -> S {
        let e = lift::<S>(self.measurements[k * self.ny + i]) - h;
        if self.output_angles[i] {
            wrap_angle(e)
        } else {
            e
        }
    }

    /// Whether stage `k` carries a measurement (every stage but the pinned copy of the
    /// single-measurement window).
    #[inline]
    pub(super) fn has_measurement(&self, k: usize) -> bool {
        !(k == 1 && self.is_single_measurement())
    }

    #[inline]
    pub(super) fn measurement_cost<S: Scalar>(&self, k: usize, x: &[S; NX]) -> S {
        if !self.has_measurement(k) {
            return lift(0.0);
        }
        self.with_measurement(x, |h| {
            let mut acc = S::from(0.0);
            for (i, &hi) in h.iter().enumerate() {
                let w = self.output_weight(k, i);
                if w != 0.0 {
                    let r = self.residual(k, i, hi);
                    acc += self.losses[i].value(r * r * w);
                }
            }
            acc
        })
    }

    pub(super) fn arrival_difference<S: Scalar>(&self, x: &[S; NX], mean: &[f64; NX]) -> [S; NX] {
        std::array::from_fn(|i| {
            let d = x[i] - mean[i];
            if self.state_angles[i] {
                wrap_angle(d)
            } else {
                d
            }
        })
    }

    pub(super) fn arrival_cost<S: Scalar>(&self, x: &[S; NX]) -> S {
        let mut cost = lift(0.0);
        if let Some((xbar, p)) = &self.arrival {
            cost += weighted_sq(&self.arrival_difference(x, xbar), p);
        }
        if let Some(a) = &self.arrival_dense {
            let e = self.arrival_difference(x, &a.mean);
            for i in 0..NX {
                for j in 0..NX {
                    if a.weight[(i, j)] != 0.0 {
                        cost += e[i] * e[j] * a.weight[(i, j)];
                    }
                }
            }
        }
        cost
    }

    pub(super) fn has_arrival(&self) -> bool {
        self.arrival.is_some() || self.arrival_dense.is_some()
    }

    /// The arrival cost's value, gradient and (constant) Hessian added in place.
    pub(super) fn add_arrival(
        &self,
        x: &[f64; NX],
        v: &mut f64,
        g: &mut SVector<f64, NX>,
        h: &mut SMatrix<f64, NX, NX>,
    ) {
        if let Some((xbar, p)) = &self.arrival {
            let e = self.arrival_difference(x, xbar);
            for i in 0..NX {
                *v += p[i] * e[i] * e[i];
                g[i] += 2.0 * p[i] * e[i];
                h[(i, i)] += 2.0 * p[i];
            }
        }
        if let Some(a) = &self.arrival_dense {
            let e = SVector::from(self.arrival_difference(x, &a.mean));
            let we = a.weight * e;
            *v += e.dot(&we);
            *g += we * 2.0;
            *h += a.weight * 2.0;
        }
    }

    /// The arrival cost's Hessian.
    pub(super) fn arrival_hessian(&self) -> SMatrix<f64, NX, NX> {
        let mut h = SMatrix::zeros();
        if let Some((_, p)) = &self.arrival {
            h += SMatrix::from_diagonal(&(*p).into()) * 2.0;
        }
        if let Some(a) = &self.arrival_dense {
            h += a.weight * 2.0;
        }
        h
    }

    /// Value, gradient and exact Hessian of the state-only part of the cost at stage `k`
    /// (measurement term, plus the arrival cost at the first stage): from the sensor's
    /// hand-written derivatives when it has them, else in one hyper-dual pass.
    pub(super) fn state_cost_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        with_arrival: bool,
    ) -> (f64, SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        if let Some(mut d) = self.state_cost_from_sensor(k, x) {
            if with_arrival {
                self.add_arrival(x, &mut d.0, &mut d.1, &mut d.2);
            }
            return d;
        }
        type Hd<const N: usize> = HyperDualSVec64<N, N>;
        let xd: [Hd<NX>; NX] =
            std::array::from_fn(|i| Hd::<NX>::from_re(x[i]).derivative1(i).derivative2(i));
        let mut c = self.measurement_cost(k, &xd);
        if with_arrival {
            c += self.arrival_cost(&xd);
        }
        (
            c.re,
            c.eps1.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1),
            c.eps1eps2
                .unwrap_generic(nalgebra::Const::<NX>, nalgebra::Const::<NX>),
        )
    }

    /// The measurement cost from the sensor's own derivatives: with `z_i = w_i r_i^2`,
    /// `r = y - h(x)`, `grad z_i = -2 w_i r_i grad h_i` and
    /// `hess z_i = 2 w_i (grad h_i grad h_i' - r_i hess h_i)`; the loss adds
    /// `rho' hess z + rho'' grad z grad z'`. The outputs' Hessians enter only through
    /// `sum_i -2 w_i rho'_i r_i hess h_i`, which the sensor sums itself
    /// ([`crate::model::Measurement::measure_weighted`]). `None` when the sensor has none.
    pub(super) fn state_cost_from_sensor(
        &self,
        k: usize,
        x: &[f64; NX],
    ) -> Option<(f64, SVector<f64, NX>, SMatrix<f64, NX, NX>)> {
        let mut value = 0.0;
        let mut g = SVector::<f64, NX>::zeros();
        let mut h = SMatrix::<f64, NX, NX>::zeros();
        if !self.has_measurement(k) {
            return Some((value, g, h));
        }
        let mut curvature = SMatrix::<f64, NX, NX>::zeros();
        let mut weigh = |i: usize, hi: f64, grad: &SVector<f64, NX>| -> f64 {
            let w = self.output_weight(k, i);
            if w == 0.0 {
                return 0.0;
            }
            let r = self.residual(k, i, hi);
            match self.losses[i] {
                Loss::Quadratic => {
                    value += w * r * r;
                    g -= grad * (2.0 * w * r);
                    h += grad * grad.transpose() * (2.0 * w);
                    -2.0 * w * r
                }
                loss => {
                    let (rho, d1, d2) = loss.derivatives(w * r * r);
                    let gz = grad * (-2.0 * w * r);
                    value += rho;
                    g += gz * d1;
                    h += grad * grad.transpose() * (2.0 * w * d1) + gz * gz.transpose() * d2;
                    -2.0 * w * r * d1
                }
            }
        };
        if !self.sensor.measure_weighted(x, &mut weigh, &mut curvature) {
            return None;
        }
        Some((value, g, h + curvature))
    }

    /// The Gauss-Newton Hessian `2 J' V J` of the measurement cost at stage `k`, each
    /// channel scaled by `rho'` of its loss when `robust` (iteratively reweighted).
    ///
    /// The Jacobian rows come from the sensor's own derivatives when it has them (asked
    /// with every Hessian weight zero, so that an output program skips its second-order
    /// sweep), else from dual numbers.
    pub(super) fn measurement_gn(
        &self,
        k: usize,
        x: &[f64; NX],
        robust: bool,
    ) -> SMatrix<f64, NX, NX> {
        if !self.has_measurement(k) {
            return SMatrix::zeros();
        }
        let mut h = SMatrix::<f64, NX, NX>::zeros();
        let mut weigh = |i: usize, hi: f64, grad: &SVector<f64, NX>| -> f64 {
            self.add_gauss_newton_term(k, i, hi, grad, robust, &mut h);
            0.0
        };
        let mut unused = SMatrix::<f64, NX, NX>::zeros();
        if self.sensor.measure_weighted(x, &mut weigh, &mut unused) {
            return h;
        }
        let xd: [DualSVec64<NX>; NX] =
            std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
        self.with_measurement(&xd, |hs| {
            let mut h = SMatrix::<f64, NX, NX>::zeros();
            for (i, hi) in hs.iter().enumerate() {
                let grad = hi.eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
                self.add_gauss_newton_term(k, i, hi.re, &grad, robust, &mut h);
            }
            h
        })
    }

    /// Adds output `i`'s Gauss-Newton term at stage `k`, `2 w_i rho'_i grad h_i grad h_i'`
    /// (`rho'_i = 1` unless `robust`), for its value `hi` and gradient `grad`, into `h`.
    fn add_gauss_newton_term(
        &self,
        k: usize,
        i: usize,
        hi: f64,
        grad: &SVector<f64, NX>,
        robust: bool,
        h: &mut SMatrix<f64, NX, NX>,
    ) {
        let wi = self.output_weight(k, i);
        if wi == 0.0 {
            return;
        }
        let ri = self.residual(k, i, hi);
        let scale = if robust {
            self.losses[i].derivatives(wi * ri * ri).1
        } else {
            1.0
        };
        *h += grad * grad.transpose() * (2.0 * wi * scale);
    }

    /// The process-noise cost `|v - c_k|^2_W` and its gradient at stage `k`.
    pub(super) fn input_cost<S: Scalar>(&self, k: usize, v: &[S; NV]) -> S {
        let c = self.nominal_input(k);
        let e: [S; NV] = std::array::from_fn(|i| v[i] - c[i]);
        if self.is_single_measurement() {
            // The dummy input of the pinned stage: held at zero.
            let mut acc = lift(0.0);
            for ei in &e {
                acc += *ei * *ei;
            }
            return acc;
        }
        if self.input_diagonal {
            let w: [f64; NV] = std::array::from_fn(|i| self.input_weight[(i, i)]);
            return weighted_sq(&e, &w);
        }
        let mut acc = lift(0.0);
        for i in 0..NV {
            for j in 0..NV {
                if self.input_weight[(i, j)] != 0.0 {
                    acc += e[i] * e[j] * self.input_weight[(i, j)];
                }
            }
        }
        acc
    }

    /// The Hessian of [`Self::input_cost`] (constant).
    pub(super) fn input_hessian(&self) -> SMatrix<f64, NV, NV> {
        if self.is_single_measurement() {
            SMatrix::identity() * 2.0
        } else {
            self.input_weight * 2.0
        }
    }
}

/// `W^-1` for a process-noise weight, read as an inverse covariance: `1 / w_i` on a
/// diagonal (zero where `w_i = 0`: no noise modelled there), else the inverse (zero if
/// singular).
fn noise_covariance<const N: usize>(w: &SMatrix<f64, N, N>, diagonal: bool) -> SMatrix<f64, N, N> {
    if diagonal {
        SMatrix::from_fn(|i, j| {
            if i == j && w[(i, i)] > 0.0 {
                1.0 / w[(i, i)]
            } else {
                0.0
            }
        })
    } else {
        spd_inverse(w).unwrap_or_else(SMatrix::zeros)
    }
}
