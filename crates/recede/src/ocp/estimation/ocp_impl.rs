//! [`MheProblem`] as an [`Ocp`]: horizon, dynamics, costs and their derivatives.

use super::{Bounds, CostDerivatives, MheProblem, NoiseForm, Ocp, StageHessian};
use crate::model::{Measurement, Scalar, StepDerivatives, StepModel};
use nalgebra::{SMatrix, SVector};

impl<F, H, const NX: usize, const NU: usize, const NV: usize> Ocp<NX, NV>
    for MheProblem<F, H, NX, NU, NV>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    fn horizon(&self) -> usize {
        if self.is_single_measurement() {
            1
        } else {
            self.controls.len()
        }
    }

    fn fixed_initial_state(&self) -> Option<[f64; NX]> {
        None
    }

    #[inline]
    fn dynamics<S: Scalar>(&self, k: usize, x: &[S; NX], v: &[S; NV]) -> [S; NX] {
        self.predict(k, x, v)
    }

    #[inline]
    fn dynamics_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        v: &[f64; NV],
        lam: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NV>> {
        if self.is_single_measurement() {
            return Some(StepDerivatives {
                f: SVector::from(*x),
                a: SMatrix::identity(),
                b: SMatrix::zeros(),
                hxx: SMatrix::zeros(),
                hux: SMatrix::zeros(),
                huu: SMatrix::zeros(),
            });
        }
        match self.form {
            NoiseForm::Actuator => {
                let u: [f64; NU] = std::array::from_fn(|i| v[i]);
                let d = self.model.step_derivatives(x, &u, lam)?;
                Some(StepDerivatives {
                    f: d.f,
                    a: d.a,
                    b: SMatrix::from_fn(|r, c| d.b[(r, c)]),
                    hxx: d.hxx,
                    hux: SMatrix::from_fn(|r, c| d.hux[(r, c)]),
                    huu: SMatrix::from_fn(|r, c| d.huu[(r, c)]),
                })
            }
            NoiseForm::Additive => {
                let d = self.model.step_derivatives(x, &self.controls[k], lam)?;
                Some(StepDerivatives {
                    f: SVector::from_fn(|i, _| d.f[i] + v[i]),
                    a: d.a,
                    b: SMatrix::from_fn(|r, c| if r == c { 1.0 } else { 0.0 }),
                    hxx: d.hxx,
                    hux: SMatrix::zeros(),
                    huu: SMatrix::zeros(),
                })
            }
        }
    }

    fn stage_cost<S: Scalar>(&self, k: usize, x: &[S; NX], v: &[S; NV]) -> S {
        let mut cost = self.measurement_cost(k, x) + self.input_cost(k, v);
        if k == 0 {
            cost += self.arrival_cost(x);
        }
        cost
    }

    #[inline]
    fn terminal_cost<S: Scalar>(&self, x: &[S; NX]) -> S {
        self.measurement_cost(self.horizon(), x)
    }

    fn state_bounds(&self, _k: usize) -> Bounds<NX> {
        self.state_bounds
    }

    fn control_bounds(&self, _k: usize) -> Bounds<NV> {
        if self.is_single_measurement() {
            Bounds::free()
        } else {
            self.control_bounds
        }
    }

    fn gauss_newton_stage(
        &self,
        k: usize,
        x: &[f64; NX],
        _v: &[f64; NV],
        h: &mut StageHessian<NX, NV>,
    ) -> bool {
        h.xx = self.measurement_gn(k, x, true);
        if k == 0 {
            h.xx += self.arrival_hessian();
        }
        h.ux = SMatrix::zeros();
        h.uu = self.input_hessian();
        true
    }

    fn stage_cost_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        v: &[f64; NV],
        out: &mut CostDerivatives<NX, NV>,
    ) -> bool {
        // The cost separates into a state part (measurement, arrival) and a quadratic
        // input part, so one hyper-dual pass over the state suffices.
        let (value, gx, hxx) = self.state_cost_derivatives(k, x, k == 0 && self.has_arrival());
        let c = self.nominal_input(k);
        let e = SVector::<f64, NV>::from_fn(|i, _| v[i] - c[i]);
        let huu = self.input_hessian();
        let gu = huu * e;
        out.value = value + 0.5 * e.dot(&gu);
        out.grad_x = gx;
        out.grad_u = gu;
        out.hessian.xx = hxx;
        out.hessian.ux = SMatrix::zeros();
        out.hessian.uu = huu;
        true
    }

    fn terminal_cost_derivatives(&self, x: &[f64; NX], out: &mut CostDerivatives<NX, NV>) -> bool {
        let (value, gx, hxx) = self.state_cost_derivatives(self.horizon(), x, false);
        out.value = value;
        out.grad_x = gx;
        out.grad_u.fill(0.0);
        out.hessian.xx = hxx;
        true
    }

    fn gauss_newton_terminal(&self, x: &[f64; NX], h: &mut SMatrix<f64, NX, NX>) -> bool {
        *h = self.measurement_gn(self.horizon(), x, true);
        true
    }
}
