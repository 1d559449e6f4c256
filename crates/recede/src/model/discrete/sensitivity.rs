//! Exact derivatives of one discrete step `F(x, u)` for any [`Dynamics`]: value,
//! Jacobians and the `w`-weighted Hessian `sum_i w_i d2 F_i`.
//!
//! The right-hand side is differentiated on its own, at each stage point of the rule
//! (one point for Euler, four for RK4), and its derivatives are propagated through the
//! stages in plain `f64` matrices, as acados' explicit Runge-Kutta integrator does:
//!
//! - forward: the stage points `X_i`, their sensitivities `S_i = d(X_i, u)/d(x, u)` and
//!   the Jacobian of `F`;
//! - backward: the adjoint weight `mu_i` of each stage derivative `k_i = f(X_i, u)`;
//! - the Hessian `sum_i S_i' (sum_j mu_ij d2 f_j(X_i, u)) S_i`, exact because every other
//!   operation of the rule is linear.
//!
//! At each point the right-hand side's derivatives come from the model's hand-written
//! [`Dynamics::rhs_derivatives`] when it has them, or else from a recording of the
//! right-hand side at that point on an operation tape ([`super::tape`]: the reference
//! that the whole-step tape of [`super::step_tape`] is tested against).

use super::tape::{self, Segment, Taped, MAX_INPUTS};
use super::StepDerivatives;
use crate::model::Dynamics;
use nalgebra::{SMatrix, SVector};

/// Derivatives of the right-hand side at one point: the value and Jacobians, and what is
/// needed to form its weighted Hessian once the weights are known.
pub(super) trait PointDerivatives<const NX: usize, const NU: usize> {
    /// Evaluates `f`, `df/dx`, `df/du` at `(x, u)` and remembers the point as `slot`.
    fn first(
        &mut self,
        slot: usize,
        x: &[f64; NX],
        u: &[f64; NU],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>);

    /// The blocks `(xx, ux, uu)` of `sum_j mu_j d2 f_j` at the point remembered as `slot`.
    fn hessian(&mut self, slot: usize, mu: &[f64; NX]) -> Blocks<NX, NU>;
}

/// The blocks of a symmetric `(x, u)` Hessian: state, mixed (control rows), control.
pub(super) struct Blocks<const NX: usize, const NU: usize> {
    pub xx: SMatrix<f64, NX, NX>,
    pub ux: SMatrix<f64, NU, NX>,
    pub uu: SMatrix<f64, NU, NU>,
}

/// A model's own derivatives ([`Dynamics::rhs_derivatives`]).
pub(super) struct HandWritten<'a, M, const NX: usize, const NU: usize> {
    pub model: &'a M,
    pub points: [([f64; NX], [f64; NU]); 4],
}

impl<M: Dynamics<NX, NU>, const NX: usize, const NU: usize> PointDerivatives<NX, NU>
    for HandWritten<'_, M, NX, NU>
{
    fn first(
        &mut self,
        slot: usize,
        x: &[f64; NX],
        u: &[f64; NU],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        self.points[slot] = (*x, *u);
        // Checked by the caller: a model either has its own derivatives or not.
        let d = self.model.rhs_derivatives(x, u, &[0.0; NX]);
        d.map_or(
            (SVector::zeros(), SMatrix::zeros(), SMatrix::zeros()),
            |d| (d.f, d.fx, d.fu),
        )
    }

    fn hessian(&mut self, slot: usize, mu: &[f64; NX]) -> Blocks<NX, NU> {
        let (x, u) = &self.points[slot];
        match self.model.rhs_derivatives(x, u, mu) {
            Some(d) => Blocks {
                xx: d.hxx,
                ux: d.hux,
                uu: d.huu,
            },
            None => Blocks {
                xx: SMatrix::zeros(),
                ux: SMatrix::zeros(),
                uu: SMatrix::zeros(),
            },
        }
    }
}

/// Automatic differentiation of the right-hand side by recording it on the operation tape
/// at each point ([`super::tape`]).
pub(super) struct Recorded<'a, M, const NX: usize, const NU: usize> {
    pub model: &'a M,
    pub segments: [Option<Segment<NX>>; 4],
}

impl<M: Dynamics<NX, NU>, const NX: usize, const NU: usize> PointDerivatives<NX, NU>
    for Recorded<'_, M, NX, NU>
{
    #[inline]
    fn first(
        &mut self,
        slot: usize,
        x: &[f64; NX],
        u: &[f64; NU],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        let mut z = [0.0; MAX_INPUTS];
        z[..NX].copy_from_slice(x);
        z[NX..NX + NU].copy_from_slice(u);
        let model = self.model;
        let mut fx = SMatrix::<f64, NX, NX>::zeros();
        let mut fu = SMatrix::<f64, NX, NU>::zeros();
        let seg = tape::record(
            &z[..NX + NU],
            |v| {
                let xs: [Taped; NX] = std::array::from_fn(|i| v[i]);
                let us: [Taped; NU] = std::array::from_fn(|i| v[NX + i]);
                model.rhs(&xs, &us)
            },
            |i, g| {
                for j in 0..NX {
                    fx[(i, j)] = g[j];
                }
                for j in 0..NU {
                    fu[(i, j)] = g[NX + j];
                }
            },
        );
        let f = SVector::<f64, NX>::from(seg.values());
        self.segments[slot] = Some(seg);
        (f, fx, fu)
    }

    #[inline]
    fn hessian(&mut self, slot: usize, mu: &[f64; NX]) -> Blocks<NX, NU> {
        let n = NX + NU;
        let Some(seg) = &self.segments[slot] else {
            return Blocks {
                xx: SMatrix::zeros(),
                ux: SMatrix::zeros(),
                uu: SMatrix::zeros(),
            };
        };
        tape::weighted_hessian(seg, mu, |h| Blocks {
            xx: SMatrix::from_fn(|i, j| h[i * n + j]),
            ux: SMatrix::from_fn(|i, j| h[(NX + i) * n + j]),
            uu: SMatrix::from_fn(|i, j| h[(NX + i) * n + NX + j]),
        })
    }
}

/// Explicit Euler, `F = x + dt f(x, u)`, from the right-hand side's derivatives at `(x, u)`.
pub(super) fn euler<P: PointDerivatives<NX, NU>, const NX: usize, const NU: usize>(
    p: &mut P,
    dt: f64,
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> StepDerivatives<NX, NU> {
    let (k, fx, fu) = p.first(0, x, u);
    let mu = SVector::<f64, NX>::from(*w) * dt;
    let h = p.hessian(0, &mu.into());
    StepDerivatives {
        f: SVector::from(*x) + k * dt,
        a: SMatrix::identity() + fx * dt,
        b: fu * dt,
        hxx: h.xx,
        hux: h.ux,
        huu: h.uu,
    }
}

/// Classical RK4 with its derivatives propagated through the four stages.
pub(super) fn rk4<P: PointDerivatives<NX, NU>, const NX: usize, const NU: usize>(
    p: &mut P,
    dt: f64,
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> StepDerivatives<NX, NU> {
    // Stage point X_{i+1} = x + A[i] dt k_i; output weights B.
    const A: [f64; 3] = [0.5, 0.5, 1.0];
    const B: [f64; 4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];
    let x0 = SVector::<f64, NX>::from(*x);
    let eye = SMatrix::<f64, NX, NX>::identity();
    // Sensitivities of the stage points (identity and zero for the first).
    let mut sx = [eye; 4];
    let mut su = [SMatrix::<f64, NX, NU>::zeros(); 4];
    let mut fxs = [SMatrix::<f64, NX, NX>::zeros(); 4];
    let mut point = *x;
    let mut out = StepDerivatives {
        f: x0,
        a: eye,
        b: SMatrix::zeros(),
        hxx: SMatrix::zeros(),
        hux: SMatrix::zeros(),
        huu: SMatrix::zeros(),
    };
    for i in 0..4 {
        let (k, fx, fu) = p.first(i, &point, u);
        fxs[i] = fx;
        let (dkx, dku) = if i == 0 {
            (fx, fu)
        } else {
            (fx * sx[i], fx * su[i] + fu)
        };
        out.f += k * (B[i] * dt);
        out.a += dkx * (B[i] * dt);
        out.b += dku * (B[i] * dt);
        if i < 3 {
            let c = A[i] * dt;
            let next = x0 + k * c;
            point = next.into();
            sx[i + 1] = eye + dkx * c;
            su[i + 1] = dku * c;
        }
    }
    // Adjoints of the stage derivatives, last to first, and the Hessian.
    let wv = SVector::<f64, NX>::from(*w);
    let mut mu = wv * (B[3] * dt);
    for i in (0..4).rev() {
        let h = p.hessian(i, &mu.into());
        if i == 0 {
            out.hxx += h.xx;
            out.hux += h.ux;
            out.huu += h.uu;
        } else {
            let (sxi, sui) = (&sx[i], &su[i]);
            let hxx_sx = h.xx * sxi;
            out.hxx += sxi.transpose() * hxx_sx;
            out.hux += (sui.transpose() * h.xx + h.ux) * sxi;
            let hux_su = h.ux * sui;
            out.huu += sui.transpose() * (h.xx * sui) + hux_su + hux_su.transpose() + h.uu;
            mu = wv * (B[i - 1] * dt) + fxs[i].transpose() * mu * (A[i - 1] * dt);
        }
    }
    out
}
