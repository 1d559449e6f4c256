use super::{weighted_sq, Bounds, CostDerivatives, Ocp, StageHessian};
use crate::model::{lift, wrap_angle, Discretized, Dynamics, Measurement, Scalar};
use nalgebra::{SMatrix, SVector};
use num_dual::{DualSVec64, HyperDualSVec64};

/// The MHE problem: the state trajectory that best explains a window of measurements and
/// commanded controls.
///
/// `min |x_0 - xbar|_P^2 + sum_{k<=M} |y_k - h(x_k)|_V^2 + sum_{k<M} |um_k - u_k|_W^2`
/// subject to the discretised dynamics and box bounds, with `x_0` free. The estimate is
/// `x_M`. Weights are diagonal; angle outputs are wrapped; a masked output (see
/// [`Measurement::informative`]) contributes nothing. The window is updated in place.
#[derive(Debug, Clone)]
pub struct EstimationOcp<M, H, const NX: usize, const NU: usize, const NY: usize> {
    /// The discretised model.
    pub model: Discretized<M>,
    /// The sensor model.
    pub sensor: H,
    /// Measurements `y_0..y_M` (`M + 1` entries).
    pub measurements: Vec<[f64; NY]>,
    /// Which outputs of each measurement count (`M + 1` entries).
    pub masks: Vec<[bool; NY]>,
    /// Commanded controls `um_0..um_{M-1}` (`M` entries).
    pub controls: Vec<[f64; NU]>,
    /// Diagonal of the measurement weight V.
    pub measurement_weight: [f64; NY],
    /// Diagonal of the control weight W.
    pub control_weight: [f64; NU],
    /// Optional arrival cost: prior mean `xbar` and the diagonal of its weight P.
    pub arrival: Option<([f64; NX], [f64; NX])>,
    /// Bounds on every state.
    pub state_bounds: Bounds<NX>,
    /// Bounds on every control.
    pub control_bounds: Bounds<NU>,
    state_angles: [bool; NX],
    output_angles: [bool; NY],
}

impl<M, H, const NX: usize, const NU: usize, const NY: usize> EstimationOcp<M, H, NX, NU, NY>
where
    M: Dynamics<NX, NU>,
    H: Measurement<NX, NY>,
{
    /// An estimation problem over an empty window; fill it with [`EstimationOcp::set_window`].
    pub fn new(
        model: Discretized<M>,
        sensor: H,
        measurement_weight: [f64; NY],
        control_weight: [f64; NU],
    ) -> Self {
        let state_angles = model.model.angle_states();
        let output_angles = sensor.angle_outputs();
        Self {
            model,
            sensor,
            measurements: Vec::new(),
            masks: Vec::new(),
            controls: Vec::new(),
            measurement_weight,
            control_weight,
            arrival: None,
            state_bounds: Bounds::free(),
            control_bounds: Bounds::free(),
            state_angles,
            output_angles,
        }
    }

    /// Replaces the window: `controls.len() + 1` measurements with their masks.
    /// Reuses the existing storage where the sizes allow.
    pub fn set_window(
        &mut self,
        measurements: &[[f64; NY]],
        masks: &[[bool; NY]],
        controls: &[[f64; NU]],
    ) {
        debug_assert_eq!(measurements.len(), controls.len() + 1);
        debug_assert_eq!(measurements.len(), masks.len());
        self.measurements.clear();
        self.measurements.extend_from_slice(measurements);
        self.masks.clear();
        self.masks.extend_from_slice(masks);
        self.controls.clear();
        self.controls.extend_from_slice(controls);
    }

    #[inline]
    fn output_residual<S: Scalar>(&self, k: usize, x: &[S; NX]) -> [S; NY] {
        let h = self.sensor.measure(x);
        let y = &self.measurements[k];
        std::array::from_fn(|i| {
            let e = lift::<S>(y[i]) - h[i];
            if self.output_angles[i] {
                wrap_angle(e)
            } else {
                e
            }
        })
    }

    #[inline]
    fn output_weight(&self, k: usize) -> [f64; NY] {
        let m = &self.masks[k];
        std::array::from_fn(|i| {
            if m[i] {
                self.measurement_weight[i]
            } else {
                0.0
            }
        })
    }

    #[inline]
    fn measurement_cost<S: Scalar>(&self, k: usize, x: &[S; NX]) -> S {
        weighted_sq(&self.output_residual(k, x), &self.output_weight(k))
    }

    fn arrival_cost<S: Scalar>(&self, x: &[S; NX]) -> S {
        match &self.arrival {
            None => lift(0.0),
            Some((xbar, p)) => {
                let e: [S; NX] = std::array::from_fn(|i| {
                    let d = x[i] - xbar[i];
                    if self.state_angles[i] {
                        wrap_angle(d)
                    } else {
                        d
                    }
                });
                weighted_sq(&e, p)
            }
        }
    }

    /// Value, gradient and exact Hessian of the state-only part of the cost at stage `k`
    /// (measurement term, plus the arrival cost at the first stage), in one hyper-dual pass.
    fn state_cost_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        with_arrival: bool,
    ) -> (f64, SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        if let Some(d) = self.sensor.measure_derivatives(x) {
            return self.state_cost_from(k, x, with_arrival, &d);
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

    /// The state part of the cost from the sensor's hand-written derivatives:
    /// `sum_i w_i r_i^2` with `r = y - h(x)` has gradient `-2 sum w_i r_i grad h_i` and
    /// Hessian `2 sum w_i (grad h_i grad h_i' - r_i hess h_i)`; the arrival cost is
    /// quadratic.
    fn state_cost_from(
        &self,
        k: usize,
        x: &[f64; NX],
        with_arrival: bool,
        d: &crate::model::MeasurementDerivatives<NX, NY>,
    ) -> (f64, SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        let y = &self.measurements[k];
        let w = self.output_weight(k);
        let mut value = 0.0;
        let mut g = SVector::<f64, NX>::zeros();
        let mut h = SMatrix::<f64, NX, NX>::zeros();
        for i in 0..NY {
            if w[i] == 0.0 {
                continue;
            }
            let mut r = y[i] - d.h[i];
            if self.output_angles[i] {
                r = wrap_angle(r);
            }
            value += w[i] * r * r;
            g -= d.gradient[i] * (2.0 * w[i] * r);
            h += (d.gradient[i] * d.gradient[i].transpose() - d.hessian[i] * r) * (2.0 * w[i]);
        }
        if with_arrival {
            if let Some((xbar, p)) = &self.arrival {
                for i in 0..NX {
                    let mut e = x[i] - xbar[i];
                    if self.state_angles[i] {
                        e = wrap_angle(e);
                    }
                    value += p[i] * e * e;
                    g[i] += 2.0 * p[i] * e;
                    h[(i, i)] += 2.0 * p[i];
                }
            }
        }
        (value, g, h)
    }

    /// The Gauss-Newton Hessian `2 J' V J` of the measurement cost at stage `k`.
    fn measurement_gn(&self, k: usize, x: &[f64; NX]) -> SMatrix<f64, NX, NX> {
        let xd: [DualSVec64<NX>; NX] =
            std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
        let r = self.output_residual(k, &xd);
        let w = self.output_weight(k);
        let mut h = SMatrix::<f64, NX, NX>::zeros();
        for (ri, wi) in r.iter().zip(w) {
            if wi != 0.0 {
                let j: SVector<f64, NX> =
                    ri.eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
                h += j * j.transpose() * (2.0 * wi);
            }
        }
        h
    }
}

impl<M, H, const NX: usize, const NU: usize, const NY: usize> Ocp<NX, NU>
    for EstimationOcp<M, H, NX, NU, NY>
where
    M: Dynamics<NX, NU>,
    H: Measurement<NX, NY>,
{
    fn horizon(&self) -> usize {
        self.controls.len()
    }

    fn fixed_initial_state(&self) -> Option<[f64; NX]> {
        None
    }

    #[inline]
    fn dynamics<S: Scalar>(&self, _k: usize, x: &[S; NX], u: &[S; NU]) -> [S; NX] {
        self.model.step(x, u)
    }

    #[inline]
    fn dynamics_derivatives(
        &self,
        _k: usize,
        x: &[f64; NX],
        u: &[f64; NU],
        lam: &[f64; NX],
    ) -> Option<crate::model::StepDerivatives<NX, NU>> {
        self.model.step_derivatives(x, u, lam)
    }

    fn stage_cost<S: Scalar>(&self, k: usize, x: &[S; NX], u: &[S; NU]) -> S {
        let um = &self.controls[k];
        let eu: [S; NU] = std::array::from_fn(|i| lift::<S>(um[i]) - u[i]);
        let mut cost = self.measurement_cost(k, x) + weighted_sq(&eu, &self.control_weight);
        if k == 0 {
            cost += self.arrival_cost(x);
        }
        cost
    }

    #[inline]
    fn terminal_cost<S: Scalar>(&self, x: &[S; NX]) -> S {
        let mut cost = self.measurement_cost(self.horizon(), x);
        if self.horizon() == 0 {
            cost += self.arrival_cost(x);
        }
        cost
    }

    fn state_bounds(&self, _k: usize) -> Bounds<NX> {
        self.state_bounds
    }

    fn control_bounds(&self, _k: usize) -> Bounds<NU> {
        self.control_bounds
    }

    fn gauss_newton_stage(
        &self,
        k: usize,
        x: &[f64; NX],
        _u: &[f64; NU],
        h: &mut StageHessian<NX, NU>,
    ) -> bool {
        h.xx = self.measurement_gn(k, x);
        if k == 0 {
            if let Some((_, p)) = &self.arrival {
                h.xx += SMatrix::from_diagonal(&(*p).into()) * 2.0;
            }
        }
        h.ux = SMatrix::zeros();
        h.uu = SMatrix::from_diagonal(&self.control_weight.into()) * 2.0;
        true
    }

    fn stage_cost_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        u: &[f64; NU],
        out: &mut CostDerivatives<NX, NU>,
    ) -> bool {
        // The cost separates into a state part (measurement, arrival) and a quadratic
        // control part, so one hyper-dual pass over the state suffices.
        let (value, gx, hxx) = self.state_cost_derivatives(k, x, k == 0 && self.arrival.is_some());
        let um = &self.controls[k];
        let mut value = value;
        for i in 0..NU {
            let w = self.control_weight[i];
            let e = u[i] - um[i];
            value += w * e * e;
            out.grad_u[i] = 2.0 * w * e;
        }
        out.value = value;
        out.grad_x = gx;
        out.hessian.xx = hxx;
        out.hessian.ux = SMatrix::zeros();
        out.hessian.uu = SMatrix::from_diagonal(&self.control_weight.into()) * 2.0;
        true
    }

    fn terminal_cost_derivatives(&self, x: &[f64; NX], out: &mut CostDerivatives<NX, NU>) -> bool {
        let n = self.horizon();
        let (value, gx, hxx) = self.state_cost_derivatives(n, x, n == 0 && self.arrival.is_some());
        out.value = value;
        out.grad_x = gx;
        out.grad_u.fill(0.0);
        out.hessian.xx = hxx;
        true
    }

    fn gauss_newton_terminal(&self, x: &[f64; NX], h: &mut SMatrix<f64, NX, NX>) -> bool {
        *h = self.measurement_gn(self.horizon(), x);
        if self.horizon() == 0 {
            if let Some((_, p)) = &self.arrival {
                *h += SMatrix::from_diagonal(&(*p).into()) * 2.0;
            }
        }
        true
    }
}
