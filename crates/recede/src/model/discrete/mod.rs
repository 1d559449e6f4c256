pub(super) mod ops;
pub(super) mod scalar_impl;
mod sensitivity;
mod step_sweep;
mod step_tape;
mod tape;

use super::{Dynamics, Scalar};
use nalgebra::{SMatrix, SVector};
use sensitivity::{HandWritten, Recorded};

/// How continuous dynamics become a discrete map over one sample time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Explicit Euler, `x+ = x + T f(x, u)` (the seed's choice).
    #[default]
    Euler,
    /// Classical fourth-order Runge-Kutta with one step per sample.
    Rk4,
}

/// Value, Jacobians and weighted Hessian of a discrete map `F(x, u)` at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepDerivatives<const NX: usize, const NU: usize> {
    /// `F(x, u)`.
    pub f: SVector<f64, NX>,
    /// `dF/dx`.
    pub a: SMatrix<f64, NX, NX>,
    /// `dF/du`.
    pub b: SMatrix<f64, NX, NU>,
    /// `sum_i w_i d2 F_i / dx2`.
    pub hxx: SMatrix<f64, NX, NX>,
    /// `sum_i w_i d2 F_i / du dx` (control rows, state columns).
    pub hux: SMatrix<f64, NU, NX>,
    /// `sum_i w_i d2 F_i / du2`.
    pub huu: SMatrix<f64, NU, NU>,
}

impl<const NX: usize, const NU: usize> StepDerivatives<NX, NU> {
    /// All zeros: the start of derivatives filled entry by entry (as generated code does).
    #[inline]
    pub fn zeros() -> Self {
        Self {
            f: SVector::zeros(),
            a: SMatrix::zeros(),
            b: SMatrix::zeros(),
            hxx: SMatrix::zeros(),
            hux: SMatrix::zeros(),
            huu: SMatrix::zeros(),
        }
    }
}

/// Continuous dynamics discretised with a sample time and an [`Integrator`]:
/// the discrete map `x+ = F(x, u)` that the multiple-shooting problems use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discretized<M> {
    /// The continuous model.
    pub model: M,
    /// Sample time in seconds.
    pub dt: f64,
    /// Integration rule.
    pub integrator: Integrator,
}

impl<M> Discretized<M> {
    /// Wraps `model` with sample time `dt` and `integrator`.
    pub fn new(model: M, dt: f64, integrator: Integrator) -> Self {
        Self {
            model,
            dt,
            integrator,
        }
    }

    /// The exact derivatives of the discrete map at `(x, u)`: `F`, its Jacobians and the
    /// `w`-weighted Hessian `sum_i w_i d2 F_i`, for either rule and any model.
    ///
    /// The first of these that the model supplies:
    /// - [`Dynamics::step_derivatives`], the whole step's derivatives for this sample time
    ///   and rule (generated code: [`crate::model::codegen::step_derivatives_source`]);
    /// - [`Dynamics::rhs_derivatives`], chained through the rule's stages;
    /// - neither: the whole step (the rule's stages and the model's right-hand side) is
    ///   recorded at `(x, u)` as a program of elementary operations and swept forward
    ///   (the Jacobians) and in reverse (first-order adjoints, which weigh the operations'
    ///   second partials into the Hessian; skipped when every weight is zero, the Hessian
    ///   then zero); a model that branches on its values is thus differentiated on the
    ///   branch it takes at that point.
    ///
    /// `None` for models with more than 32 states and controls together, and for a model
    /// differentiated inside another model's right-hand side: the solver then
    /// differentiates [`Discretized::step`] whole with dual numbers.
    pub fn step_derivatives<const NX: usize, const NU: usize>(
        &self,
        x: &[f64; NX],
        u: &[f64; NU],
        w: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NU>>
    where
        M: Dynamics<NX, NU>,
    {
        let t = self.dt;
        if let Some(d) = self.model.step_derivatives(t, self.integrator, x, u, w) {
            return Some(d);
        }
        if let Some(d) = self.model.rhs_derivatives(x, u, w) {
            if self.integrator == Integrator::Euler {
                return Some(StepDerivatives {
                    f: SVector::from(*x) + d.f * t,
                    a: SMatrix::identity() + d.fx * t,
                    b: d.fu * t,
                    hxx: d.hxx * t,
                    hux: d.hux * t,
                    huu: d.huu * t,
                });
            }
            let mut p = HandWritten {
                model: &self.model,
                points: [([0.0; NX], [0.0; NU]); 4],
            };
            return Some(sensitivity::rk4(&mut p, t, x, u, w));
        }
        step_tape::derivatives(|x, u| self.step(x, u), x, u, w)
    }

    /// [`Discretized::step_derivatives`] for a model without hand-written derivatives by the
    /// earlier path: the right-hand side recorded at every stage point on its own, and its
    /// derivatives propagated through the stages in `f64` matrices. The independent
    /// reference that tests and benchmarks compare the whole-step tape with. `None` above
    /// 32 states and controls.
    #[doc(hidden)]
    pub fn step_derivatives_recorded<const NX: usize, const NU: usize>(
        &self,
        x: &[f64; NX],
        u: &[f64; NU],
        w: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NU>>
    where
        M: Dynamics<NX, NU>,
    {
        if NX + NU > tape::MAX_INPUTS {
            return None;
        }
        tape::clear();
        let mut p = Recorded {
            model: &self.model,
            segments: [None; 4],
        };
        Some(match self.integrator {
            Integrator::Euler => sensitivity::euler(&mut p, self.dt, x, u, w),
            Integrator::Rk4 => sensitivity::rk4(&mut p, self.dt, x, u, w),
        })
    }

    /// The discrete map `F(x, u)` over one sample.
    #[inline]
    pub fn step<S: Scalar, const NX: usize, const NU: usize>(
        &self,
        x: &[S; NX],
        u: &[S; NU],
    ) -> [S; NX]
    where
        M: Dynamics<NX, NU>,
    {
        integrate(&self.model, self.integrator, self.dt, x, u)
    }
}

/// One step of `integrator` over `dt` of `model`'s right-hand side ([`Discretized::step`]),
/// with a sample time of any number type `D` that scales `S`: an `f64`, or the symbolic
/// number with which generated code keeps the sample time an input.
#[inline]
pub(crate) fn integrate<S, D, M, const NX: usize, const NU: usize>(
    model: &M,
    integrator: Integrator,
    dt: D,
    x: &[S; NX],
    u: &[S; NU],
) -> [S; NX]
where
    M: Dynamics<NX, NU>,
    S: Scalar + std::ops::Mul<D, Output = S>,
    D: Copy + std::ops::Mul<f64, Output = D> + std::ops::Div<f64, Output = D>,
{
    // In-place updates rather than `array::from_fn`: with second-order dual numbers an
    // element is a few hundred bytes, and every extra move is a memcpy.
    match integrator {
        Integrator::Euler => {
            let f = model.rhs(x, u);
            let mut next = *x;
            for i in 0..NX {
                next[i] += f[i] * dt;
            }
            next
        }
        Integrator::Rk4 => {
            let half = dt * 0.5;
            let mut acc = model.rhs(x, u);
            let mut stage = *x;
            for i in 0..NX {
                stage[i] += acc[i] * half;
            }
            let k2 = model.rhs(&stage, u);
            stage = *x;
            for i in 0..NX {
                stage[i] += k2[i] * half;
                acc[i] += k2[i] * 2.0;
            }
            let k3 = model.rhs(&stage, u);
            stage = *x;
            for i in 0..NX {
                stage[i] += k3[i] * dt;
                acc[i] += k3[i] * 2.0;
            }
            let k4 = model.rhs(&stage, u);
            let sixth = dt / 6.0;
            let mut next = *x;
            for i in 0..NX {
                acc[i] += k4[i];
                next[i] += acc[i] * sixth;
            }
            next
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Unicycle;

    #[test]
    fn euler_matches_the_seed_formula() {
        let d = Discretized::new(Unicycle, 0.1, Integrator::Euler);
        let x = d.step(&[1.0, 2.0, 0.3], &[0.5, -0.2]);
        assert!((x[0] - (1.0 + 0.1 * 0.5 * 0.3f64.cos())).abs() < 1e-15);
        assert!((x[1] - (2.0 + 0.1 * 0.5 * 0.3f64.sin())).abs() < 1e-15);
        assert!((x[2] - (0.3 - 0.02)).abs() < 1e-15);
    }

    #[test]
    fn rk4_matches_the_exact_arc_of_a_turning_unicycle() {
        // Constant v, omega: the exact solution is a circular arc.
        let (v, w, t) = (0.6, 0.7, 0.2);
        let d = Discretized::new(Unicycle, t, Integrator::Rk4);
        let x = d.step(&[0.0, 0.0, 0.4], &[v, w]);
        let th1 = 0.4 + w * t;
        let ex = v / w * (th1.sin() - 0.4f64.sin());
        let ey = -v / w * (th1.cos() - 0.4f64.cos());
        assert!((x[0] - ex).abs() < 1e-6, "{} vs {ex}", x[0]);
        assert!((x[1] - ey).abs() < 1e-6);
        assert!((x[2] - th1).abs() < 1e-14);
    }
}
