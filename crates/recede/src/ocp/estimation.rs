use super::{weighted_sq, Bounds, CostDerivatives, Ocp, StageHessian};
use crate::model::{angle_outputs, lift, wrap_angle, Discretized, Dynamics, Measurement, Scalar};
use nalgebra::{SMatrix, SVector};
use num_dual::{DualSVec64, HyperDualSVec64};

/// Sensors with at most this many outputs are evaluated in a buffer on the stack.
const INLINE_OUTPUTS: usize = 8;

/// Problem data that does not fit the problem's dimensions.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProblemDataError {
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
}

fn check_len(name: &'static str, expected: usize, got: usize) -> Result<(), ProblemDataError> {
    if expected == got {
        Ok(())
    } else {
        Err(ProblemDataError::Length {
            name,
            expected,
            got,
        })
    }
}

/// The MHE problem: the state trajectory that best explains a window of measurements and
/// commanded controls.
///
/// `min |x_0 - xbar|_P^2 + sum_{k<=M} |y_k - h(x_k)|_V^2 + sum_{k<M} |um_k - u_k|_W^2`
/// subject to the discretised dynamics and box bounds, with `x_0` free. The estimate is
/// `x_M`. Weights are diagonal; angle outputs are wrapped; a masked output (see
/// [`Measurement::informative`]) contributes nothing. The sensor's number of outputs `NY`
/// is known at run time; the window's measurements and masks are stored flat (`NY` per
/// stage) and updated in place.
#[derive(Debug, Clone)]
pub struct EstimationOcp<M, H, const NX: usize, const NU: usize> {
    /// The discretised model.
    pub model: Discretized<M>,
    sensor: H,
    /// Measurements `y_0..y_M`, `NY` each, flat.
    measurements: Vec<f64>,
    /// Which outputs of each measurement count, `NY` each, flat.
    masks: Vec<bool>,
    /// Commanded controls `um_0..um_{M-1}` (`M` entries).
    controls: Vec<[f64; NU]>,
    /// Diagonal of the measurement weight V (`NY` entries).
    measurement_weight: Vec<f64>,
    /// Diagonal of the control weight W.
    pub control_weight: [f64; NU],
    /// Optional arrival cost: prior mean `xbar` and the diagonal of its weight P.
    pub arrival: Option<([f64; NX], [f64; NX])>,
    /// Bounds on every state.
    pub state_bounds: Bounds<NX>,
    /// Bounds on every control.
    pub control_bounds: Bounds<NU>,
    ny: usize,
    state_angles: [bool; NX],
    output_angles: Vec<bool>,
}

impl<M, H, const NX: usize, const NU: usize> EstimationOcp<M, H, NX, NU>
where
    M: Dynamics<NX, NU>,
    H: Measurement<NX>,
{
    /// An estimation problem over an empty window; fill it with
    /// [`EstimationOcp::set_window`]. `measurement_weight` has one entry per sensor output.
    pub fn new(
        model: Discretized<M>,
        sensor: H,
        measurement_weight: &[f64],
        control_weight: [f64; NU],
    ) -> Result<Self, ProblemDataError> {
        let ny = sensor.outputs();
        check_len("measurement_weight", ny, measurement_weight.len())?;
        let state_angles = model.model.angle_states();
        let output_angles = angle_outputs(&sensor);
        Ok(Self {
            model,
            sensor,
            measurements: Vec::new(),
            masks: Vec::new(),
            controls: Vec::new(),
            measurement_weight: measurement_weight.to_vec(),
            control_weight,
            arrival: None,
            state_bounds: Bounds::free(),
            control_bounds: Bounds::free(),
            ny,
            state_angles,
            output_angles,
        })
    }

    /// The sensor model.
    pub fn sensor(&self) -> &H {
        &self.sensor
    }

    /// The number of sensor outputs `NY`.
    pub fn outputs(&self) -> usize {
        self.ny
    }

    /// The diagonal of the measurement weight V.
    pub fn measurement_weight(&self) -> &[f64] {
        &self.measurement_weight
    }

    /// Replaces the diagonal of the measurement weight V (one entry per output).
    pub fn set_measurement_weight(&mut self, weight: &[f64]) -> Result<(), ProblemDataError> {
        check_len("measurement_weight", self.ny, weight.len())?;
        self.measurement_weight.copy_from_slice(weight);
        Ok(())
    }

    /// The measurement of window stage `k`.
    pub fn measurement(&self, k: usize) -> &[f64] {
        &self.measurements[k * self.ny..(k + 1) * self.ny]
    }

    /// Which outputs of the measurement of window stage `k` count.
    pub fn mask(&self, k: usize) -> &[bool] {
        &self.masks[k * self.ny..(k + 1) * self.ny]
    }

    /// The number of measurements in the window (`M + 1`, or 0 before the first
    /// [`EstimationOcp::set_window`]).
    pub fn measurement_count(&self) -> usize {
        if self.ny == 0 {
            if self.measurements.is_empty() && self.controls.is_empty() {
                0
            } else {
                self.controls.len() + 1
            }
        } else {
            self.measurements.len() / self.ny
        }
    }

    /// The commanded controls of the window.
    pub fn controls(&self) -> &[[f64; NU]] {
        &self.controls
    }

    /// Replaces the window: `controls.len() + 1` measurements of `NY` outputs each, flat,
    /// with their masks (same layout). Reuses the existing storage.
    pub fn set_window(
        &mut self,
        measurements: &[f64],
        masks: &[bool],
        controls: &[[f64; NU]],
    ) -> Result<(), ProblemDataError> {
        let expected = (controls.len() + 1) * self.ny;
        check_len("measurements", expected, measurements.len())?;
        check_len("masks", expected, masks.len())?;
        self.measurements.clear();
        self.measurements.extend_from_slice(measurements);
        self.masks.clear();
        self.masks.extend_from_slice(masks);
        self.controls.clear();
        self.controls.extend_from_slice(controls);
        Ok(())
    }

    /// The weight of output `i` at stage `k` (zero when masked).
    #[inline]
    fn output_weight(&self, k: usize, i: usize) -> f64 {
        if self.masks[k * self.ny + i] {
            self.measurement_weight[i]
        } else {
            0.0
        }
    }

    /// Calls `f` with `h(x)`, evaluated in a stack buffer for small sensors.
    #[inline]
    fn with_measurement<S: Scalar, R>(&self, x: &[S; NX], f: impl FnOnce(&[S]) -> R) -> R {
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
    fn residual<S: Scalar>(&self, k: usize, i: usize, h: S) -> S {
        let e = lift::<S>(self.measurements[k * self.ny + i]) - h;
        if self.output_angles[i] {
            wrap_angle(e)
        } else {
            e
        }
    }

    #[inline]
    fn measurement_cost<S: Scalar>(&self, k: usize, x: &[S; NX]) -> S {
        self.with_measurement(x, |h| {
            let mut acc = S::from(0.0);
            for (i, &hi) in h.iter().enumerate() {
                let w = self.output_weight(k, i);
                if w != 0.0 {
                    let r = self.residual(k, i, hi);
                    acc += r * r * w;
                }
            }
            acc
        })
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
    /// (measurement term, plus the arrival cost at the first stage): from the sensor's
    /// hand-written derivatives when it has them, else in one hyper-dual pass.
    fn state_cost_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        with_arrival: bool,
    ) -> (f64, SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        if let Some(d) = self.state_cost_from_sensor(k, x, with_arrival) {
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

    /// The state part of the cost from the sensor's hand-written derivatives:
    /// `sum_i w_i r_i^2` with `r = y - h(x)` has gradient `-2 sum w_i r_i grad h_i` and
    /// Hessian `2 sum w_i (grad h_i grad h_i' - r_i hess h_i)`; the arrival cost is
    /// quadratic. `None` when the sensor has no hand-written derivatives.
    fn state_cost_from_sensor(
        &self,
        k: usize,
        x: &[f64; NX],
        with_arrival: bool,
    ) -> Option<(f64, SVector<f64, NX>, SMatrix<f64, NX, NX>)> {
        let mut value = 0.0;
        let mut g = SVector::<f64, NX>::zeros();
        let mut h = SMatrix::<f64, NX, NX>::zeros();
        let mut sink = |i: usize, hi: f64, grad: &SVector<f64, NX>, hess: &SMatrix<f64, NX, NX>| {
            let w = self.output_weight(k, i);
            if w == 0.0 {
                return;
            }
            let r = self.residual(k, i, hi);
            value += w * r * r;
            g -= grad * (2.0 * w * r);
            h += (grad * grad.transpose() - hess * r) * (2.0 * w);
        };
        if !self.sensor.measure_derivatives(x, &mut sink) {
            return None;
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
        Some((value, g, h))
    }

    /// The Gauss-Newton Hessian `2 J' V J` of the measurement cost at stage `k`.
    fn measurement_gn(&self, k: usize, x: &[f64; NX]) -> SMatrix<f64, NX, NX> {
        let xd: [DualSVec64<NX>; NX] =
            std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
        self.with_measurement(&xd, |hs| {
            let mut h = SMatrix::<f64, NX, NX>::zeros();
            for (i, &hi) in hs.iter().enumerate() {
                let wi = self.output_weight(k, i);
                if wi != 0.0 {
                    let ri = self.residual(k, i, hi);
                    let j: SVector<f64, NX> =
                        ri.eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
                    h += j * j.transpose() * (2.0 * wi);
                }
            }
            h
        })
    }
}

impl<M, H, const NX: usize, const NU: usize> Ocp<NX, NU> for EstimationOcp<M, H, NX, NU>
where
    M: Dynamics<NX, NU>,
    H: Measurement<NX>,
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
