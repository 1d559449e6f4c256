//! Exact derivatives of a stage by forward-mode automatic differentiation.
//!
//! First derivatives use vector dual numbers (one pass for the state directions, one for
//! the control directions); second derivatives use vector hyper-dual numbers over the
//! (x, x), (x, u) and (u, u) direction pairs, so no pass needs the combined dimension
//! `NX + NU` as a type.

use crate::model::{lift, Scalar};
use crate::ocp::{Ocp, MAX_PATH_CONSTRAINTS};
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, DualSVec64, HyperDualSVec64};

/// A scalar function of one stage's `(x, u)`, evaluated with any number type.
pub(crate) trait StageFunction<const NX: usize, const NU: usize> {
    fn eval<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> S;
}

/// Hessian blocks of a [`StageFunction`].
pub(crate) struct SecondOrder<const NX: usize, const NU: usize> {
    pub hxx: SMatrix<f64, NX, NX>,
    pub hux: SMatrix<f64, NU, NX>,
    pub huu: SMatrix<f64, NU, NU>,
}

#[inline]
fn constant<S: Scalar, const N: usize>(v: &[f64; N]) -> [S; N] {
    std::array::from_fn(|i| lift(v[i]))
}

/// Hessian of `f` at `(x, u)` in three hyper-dual passes.
pub(crate) fn second_order<F: StageFunction<NX, NU>, const NX: usize, const NU: usize>(
    f: &F,
    x: &[f64; NX],
    u: &[f64; NU],
) -> SecondOrder<NX, NU> {
    type Hd<const M: usize, const N: usize> = HyperDualSVec64<M, N>;
    // (x, x): gradient in x and the state block.
    let xd: [Hd<NX, NX>; NX] =
        std::array::from_fn(|i| Hd::<NX, NX>::from_re(x[i]).derivative1(i).derivative2(i));
    let rxx = f.eval(&xd, &constant(u));
    // (u, u): gradient in u and the control block.
    let ud: [Hd<NU, NU>; NU] =
        std::array::from_fn(|i| Hd::<NU, NU>::from_re(u[i]).derivative1(i).derivative2(i));
    let ruu = f.eval(&constant(x), &ud);
    // (x, u): the mixed block.
    let xm: [Hd<NX, NU>; NX] = std::array::from_fn(|i| Hd::<NX, NU>::from_re(x[i]).derivative1(i));
    let um: [Hd<NX, NU>; NU] = std::array::from_fn(|i| Hd::<NX, NU>::from_re(u[i]).derivative2(i));
    let rxu = f.eval(&xm, &um);
    let hxu: SMatrix<f64, NX, NU> = rxu.eps1eps2.unwrap_generic(Const::<NX>, Const::<NU>);
    SecondOrder {
        hxx: rxx.eps1eps2.unwrap_generic(Const::<NX>, Const::<NX>),
        hux: hxu.transpose(),
        huu: ruu.eps1eps2.unwrap_generic(Const::<NU>, Const::<NU>),
    }
}

/// Value, gradient and Hessian of a function of `x` alone (the terminal stage).
pub(crate) fn second_order_x<F: StageFunction<NX, 0>, const NX: usize>(
    f: &F,
    x: &[f64; NX],
) -> (f64, SVector<f64, NX>, SMatrix<f64, NX, NX>) {
    let xd: [HyperDualSVec64<NX, NX>; NX] = std::array::from_fn(|i| {
        HyperDualSVec64::<NX, NX>::from_re(x[i])
            .derivative1(i)
            .derivative2(i)
    });
    let r = f.eval(&xd, &[]);
    (
        r.re,
        r.eps1.unwrap_generic(Const::<NX>, U1),
        r.eps1eps2.unwrap_generic(Const::<NX>, Const::<NX>),
    )
}

/// Dynamics, cost and their derivatives at one stage (no path constraints).
pub(crate) struct StageDerivatives<const NX: usize, const NU: usize> {
    pub f: SVector<f64, NX>,
    pub a: SMatrix<f64, NX, NX>,
    pub b: SMatrix<f64, NX, NU>,
    pub cost: f64,
    pub gx: SVector<f64, NX>,
    pub gu: SVector<f64, NU>,
    /// Hessian of `l_k + lam' F_k` (only filled by [`stage_second_order`]).
    pub hxx: SMatrix<f64, NX, NX>,
    pub hux: SMatrix<f64, NU, NX>,
    pub huu: SMatrix<f64, NU, NU>,
}

/// Dynamics (and the cost, when `with_cost`) with first derivatives, in two dual passes.
pub(crate) fn stage_first_order<P: Ocp<NX, NU>, const NX: usize, const NU: usize>(
    p: &P,
    k: usize,
    x: &[f64; NX],
    u: &[f64; NU],
    with_cost: bool,
) -> StageDerivatives<NX, NU> {
    let xd: [DualSVec64<NX>; NX] =
        std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
    let uc = constant(u);
    let fx = p.dynamics(k, &xd, &uc);
    let lx = if with_cost {
        p.stage_cost(k, &xd, &uc)
    } else {
        DualSVec64::<NX>::from_re(0.0)
    };
    let ud: [DualSVec64<NU>; NU] =
        std::array::from_fn(|i| DualSVec64::<NU>::from_re(u[i]).derivative(i));
    let xc = constant(x);
    let fu = p.dynamics(k, &xc, &ud);
    let lu = if with_cost {
        p.stage_cost(k, &xc, &ud)
    } else {
        DualSVec64::<NU>::from_re(0.0)
    };
    let mut out = StageDerivatives {
        f: SVector::zeros(),
        a: SMatrix::zeros(),
        b: SMatrix::zeros(),
        cost: lx.re,
        gx: lx.eps.unwrap_generic(Const::<NX>, U1),
        gu: lu.eps.unwrap_generic(Const::<NU>, U1),
        hxx: SMatrix::zeros(),
        hux: SMatrix::zeros(),
        huu: SMatrix::zeros(),
    };
    for i in 0..NX {
        out.f[i] = fx[i].re;
        let rx: SVector<f64, NX> = fx[i].eps.unwrap_generic(Const::<NX>, U1);
        let ru: SVector<f64, NU> = fu[i].eps.unwrap_generic(Const::<NU>, U1);
        out.a.set_row(i, &rx.transpose());
        out.b.set_row(i, &ru.transpose());
    }
    out
}

/// Dynamics (and the cost, when `with_cost`) with first derivatives and the Hessian of
/// `l_k + lam' F_k` (or of `lam' F_k`), in three hyper-dual passes that evaluate dynamics
/// and cost together.
///
/// Second-order duals over the state directions, over the control directions, and
/// hyper-duals over the mixed pairs: three evaluations of small number types. (One joint
/// pass over all `NX + NU` directions was measured slower: its number type is several
/// hundred bytes, and moving it costs more than the two extra evaluations.)
pub(crate) fn stage_second_order<P: Ocp<NX, NU>, const NX: usize, const NU: usize>(
    p: &P,
    k: usize,
    x: &[f64; NX],
    u: &[f64; NU],
    lam_next: &SVector<f64, NX>,
    with_cost: bool,
) -> StageDerivatives<NX, NU> {
    type Hd<const M: usize, const N: usize> = HyperDualSVec64<M, N>;
    type D2<const N: usize> = Dual2SVec64<N>;
    // (x, x): second-order duals over the state directions.
    let xd: [D2<NX>; NX] = std::array::from_fn(|i| D2::<NX>::from_re(x[i]).derivative(i));
    let uc = constant(u);
    let fxx = p.dynamics(k, &xd, &uc);
    let lxx = if with_cost {
        p.stage_cost(k, &xd, &uc)
    } else {
        D2::<NX>::from_re(0.0)
    };
    // (u, u)
    let ud: [D2<NU>; NU] = std::array::from_fn(|i| D2::<NU>::from_re(u[i]).derivative(i));
    let xc = constant(x);
    let fuu = p.dynamics(k, &xc, &ud);
    let luu = if with_cost {
        p.stage_cost(k, &xc, &ud)
    } else {
        D2::<NU>::from_re(0.0)
    };
    // (x, u): hyper-dual numbers with state directions on one part, control on the other.
    let xm: [Hd<NX, NU>; NX] = std::array::from_fn(|i| Hd::<NX, NU>::from_re(x[i]).derivative1(i));
    let um: [Hd<NX, NU>; NU] = std::array::from_fn(|i| Hd::<NX, NU>::from_re(u[i]).derivative2(i));
    let fxu = p.dynamics(k, &xm, &um);
    let lxu = if with_cost {
        p.stage_cost(k, &xm, &um)
    } else {
        Hd::<NX, NU>::from_re(0.0)
    };

    let mut lag_xx = lxx;
    let mut lag_uu = luu;
    let mut lag_xu = lxu;
    let mut out = StageDerivatives {
        f: SVector::zeros(),
        a: SMatrix::zeros(),
        b: SMatrix::zeros(),
        cost: lxx.re,
        gx: lxx.v1.unwrap_generic(U1, Const::<NX>).transpose(),
        gu: luu.v1.unwrap_generic(U1, Const::<NU>).transpose(),
        hxx: SMatrix::zeros(),
        hux: SMatrix::zeros(),
        huu: SMatrix::zeros(),
    };
    for i in 0..NX {
        out.f[i] = fxx[i].re;
        let rx: SMatrix<f64, 1, NX> = fxx[i].v1.unwrap_generic(U1, Const::<NX>);
        let ru: SMatrix<f64, 1, NU> = fuu[i].v1.unwrap_generic(U1, Const::<NU>);
        out.a.set_row(i, &rx);
        out.b.set_row(i, &ru);
        let l = lam_next[i];
        if l != 0.0 {
            lag_xx += fxx[i] * l;
            lag_uu += fuu[i] * l;
            lag_xu += fxu[i] * l;
        }
    }
    out.hxx = lag_xx.v2.unwrap_generic(Const::<NX>, Const::<NX>);
    out.huu = lag_uu.v2.unwrap_generic(Const::<NU>, Const::<NU>);
    let hxu: SMatrix<f64, NX, NU> = lag_xu.eps1eps2.unwrap_generic(Const::<NX>, Const::<NU>);
    out.hux = hxu.transpose();
    out
}

/// The curvature `z' g_k` of the path constraints as a [`StageFunction`].
pub(crate) struct ConstraintLagrangian<'a, P> {
    pub problem: &'a P,
    pub k: usize,
    pub z: &'a [f64],
}

impl<P: Ocp<NX, NU>, const NX: usize, const NU: usize> StageFunction<NX, NU>
    for ConstraintLagrangian<'_, P>
{
    #[inline]
    fn eval<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> S {
        let m = self.z.len();
        let mut g = [lift::<S>(0.0); MAX_PATH_CONSTRAINTS];
        self.problem
            .path_constraints(self.k, x, Some(u), &mut g[..m]);
        let mut acc: S = lift(0.0);
        for i in 0..m {
            acc += g[i] * self.z[i];
        }
        acc
    }
}

/// The stage cost `l_k` as a [`StageFunction`].
pub(crate) struct StageCost<'a, P> {
    pub problem: &'a P,
    pub k: usize,
}

impl<P: Ocp<NX, NU>, const NX: usize, const NU: usize> StageFunction<NX, NU> for StageCost<'_, P> {
    #[inline]
    fn eval<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> S {
        self.problem.stage_cost(self.k, x, u)
    }
}

/// The terminal cost `l_N` as a [`StageFunction`] of `x` alone.
pub(crate) struct TerminalCost<'a, P, const NU: usize> {
    pub problem: &'a P,
}

impl<P: Ocp<NX, NU>, const NX: usize, const NU: usize> StageFunction<NX, 0>
    for TerminalCost<'_, P, NU>
{
    #[inline]
    fn eval<S: Scalar>(&self, x: &[S; NX], _u: &[S; 0]) -> S {
        self.problem.terminal_cost(x)
    }
}

/// The terminal Lagrangian `w_l l_N + z' g_N`.
pub(crate) struct TerminalLagrangian<'a, P, const NU: usize> {
    pub problem: &'a P,
    pub k: usize,
    pub cost_weight: f64,
    pub z: &'a [f64],
}

impl<P: Ocp<NX, NU>, const NX: usize, const NU: usize> StageFunction<NX, 0>
    for TerminalLagrangian<'_, P, NU>
{
    #[inline]
    fn eval<S: Scalar>(&self, x: &[S; NX], _u: &[S; 0]) -> S {
        let mut acc: S = lift(0.0);
        if self.cost_weight != 0.0 {
            acc += self.problem.terminal_cost(x) * self.cost_weight;
        }
        let m = self.z.len();
        if m > 0 {
            let mut g = [lift::<S>(0.0); MAX_PATH_CONSTRAINTS];
            self.problem.path_constraints(self.k, x, None, &mut g[..m]);
            for i in 0..m {
                acc += g[i] * self.z[i];
            }
        }
        acc
    }
}

/// Values and Jacobians of the path constraints at stage `k` (`u = None` at the terminal
/// stage), written into the output slices.
pub(crate) fn constraint_jacobians<P: Ocp<NX, NU>, const NX: usize, const NU: usize>(
    p: &P,
    k: usize,
    x: &[f64; NX],
    u: Option<&[f64; NU]>,
    g: &mut [f64],
    gx: &mut [SVector<f64, NX>],
    gu: &mut [SVector<f64, NU>],
) {
    let m = g.len();
    if m == 0 {
        return;
    }
    let xd: [DualSVec64<NX>; NX] =
        std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
    let mut out = [DualSVec64::<NX>::from_re(0.0); MAX_PATH_CONSTRAINTS];
    let uc: Option<[DualSVec64<NX>; NU]> = u.map(constant);
    p.path_constraints(k, &xd, uc.as_ref(), &mut out[..m]);
    for i in 0..m {
        g[i] = out[i].re;
        gx[i] = out[i].eps.unwrap_generic(Const::<NX>, U1);
    }
    match u {
        Some(u) => {
            let ud: [DualSVec64<NU>; NU] =
                std::array::from_fn(|i| DualSVec64::<NU>::from_re(u[i]).derivative(i));
            let mut out = [DualSVec64::<NU>::from_re(0.0); MAX_PATH_CONSTRAINTS];
            p.path_constraints(k, &constant(x), Some(&ud), &mut out[..m]);
            for i in 0..m {
                gu[i] = out[i].eps.unwrap_generic(Const::<NU>, U1);
            }
        }
        None => gu[..m].iter_mut().for_each(|v| *v = SVector::zeros()),
    }
}

#[cfg(test)]
mod tests {
    //! Automatic derivatives against central finite differences of plain `f64` evaluations.
    use super::*;
    use crate::model::{Discretized, Integrator, RangeBearing, Unicycle};
    use crate::ocp::{Bounds, CostDerivatives, EstimationOcp, TrackingOcp};

    fn lagrangian<P: Ocp<3, 2>>(p: &P, k: usize, z: &[f64; 5], lam: &[f64; 3]) -> f64 {
        let x = [z[0], z[1], z[2]];
        let u = [z[3], z[4]];
        let f = p.dynamics(k, &x, &u);
        p.stage_cost(k, &x, &u) + (0..3).map(|i| lam[i] * f[i]).sum::<f64>()
    }

    fn check<P: Ocp<3, 2>>(p: &P, k: usize, x: [f64; 3], u: [f64; 2], lam: [f64; 3]) {
        let lam_v = SVector::<f64, 3>::from(lam);
        let joint = stage_second_order(p, k, &x, &u, &lam_v, true);
        let first = stage_first_order(p, k, &x, &u, true);
        let z0 = [x[0], x[1], x[2], u[0], u[1]];
        let h = 1e-6;
        // First derivatives: dynamics Jacobian and cost gradient.
        for j in 0..5 {
            let (mut zp, mut zm) = (z0, z0);
            zp[j] += h;
            zm[j] -= h;
            let fp = p.dynamics(k, &[zp[0], zp[1], zp[2]], &[zp[3], zp[4]]);
            let fm = p.dynamics(k, &[zm[0], zm[1], zm[2]], &[zm[3], zm[4]]);
            let cp = p.stage_cost(k, &[zp[0], zp[1], zp[2]], &[zp[3], zp[4]]);
            let cm = p.stage_cost(k, &[zm[0], zm[1], zm[2]], &[zm[3], zm[4]]);
            let dc = (cp - cm) / (2.0 * h);
            let ad_c = if j < 3 { joint.gx[j] } else { joint.gu[j - 3] };
            assert!(
                (dc - ad_c).abs() < 1e-5 * (1.0 + dc.abs()),
                "cost gradient {j}: fd {dc} ad {ad_c}"
            );
            for i in 0..3 {
                let df = (fp[i] - fm[i]) / (2.0 * h);
                let ad = if j < 3 {
                    joint.a[(i, j)]
                } else {
                    joint.b[(i, j - 3)]
                };
                assert!((df - ad).abs() < 1e-7, "dF{i}/dz{j}: fd {df} ad {ad}");
                let ad1 = if j < 3 {
                    first.a[(i, j)]
                } else {
                    first.b[(i, j - 3)]
                };
                assert!((ad1 - ad).abs() < 1e-12);
            }
        }
        // Second derivatives of the Lagrangian by second differences.
        let hh = 1e-4;
        let ad_h = |i: usize, j: usize, d: &StageDerivatives<3, 2>| match (i < 3, j < 3) {
            (true, true) => d.hxx[(i, j)],
            (false, true) => d.hux[(i - 3, j)],
            (true, false) => d.hux[(j - 3, i)],
            (false, false) => d.huu[(i - 3, j - 3)],
        };
        for i in 0..5 {
            for j in 0..5 {
                let mut e = [[z0; 2]; 2];
                for (a, sa) in [(0, 1.0), (1, -1.0)] {
                    for (b, sb) in [(0, 1.0), (1, -1.0)] {
                        e[a][b][i] += sa * hh;
                        e[a][b][j] += sb * hh;
                    }
                }
                let l = |z: &[f64; 5]| lagrangian(p, k, z, &lam);
                let fd = (l(&e[0][0]) - l(&e[0][1]) - l(&e[1][0]) + l(&e[1][1])) / (4.0 * hh * hh);
                let ad = ad_h(i, j, &joint);
                assert!(
                    (fd - ad).abs() < 1e-4 * (1.0 + fd.abs()),
                    "H[{i}][{j}]: fd {fd} ad {ad}"
                );
            }
        }
        // A problem's own dynamics derivatives agree with automatic differentiation.
        if let Some(dd) = p.dynamics_derivatives(k, &x, &u, &lam) {
            let ad = stage_second_order(p, k, &x, &u, &lam_v, false);
            assert!((dd.f - ad.f).amax() < 1e-14);
            assert!((dd.a - ad.a).amax() < 1e-13);
            assert!((dd.b - ad.b).amax() < 1e-13);
            assert!((dd.hxx - ad.hxx).amax() < 1e-12, "{} vs {}", dd.hxx, ad.hxx);
            assert!((dd.hux - ad.hux).amax() < 1e-12, "{} vs {}", dd.hux, ad.hux);
            assert!((dd.huu - ad.huu).amax() < 1e-12);
        } else {
            assert!(!dynamics_hook_expected(p));
        }
        // A problem's own cost derivatives agree with automatic differentiation.
        let mut own = CostDerivatives::<3, 2>::default();
        if p.stage_cost_derivatives(k, &x, &u, &mut own) {
            let ad = stage_second_order(p, k, &x, &u, &SVector::zeros(), true);
            assert!((own.value - ad.cost).abs() < 1e-12 * (1.0 + ad.cost.abs()));
            assert!((own.grad_x - ad.gx).amax() < 1e-9 * (1.0 + ad.gx.amax()));
            assert!((own.grad_u - ad.gu).amax() < 1e-9 * (1.0 + ad.gu.amax()));
            assert!((own.hessian.xx - ad.hxx).amax() < 1e-8 * (1.0 + ad.hxx.amax()));
            assert!((own.hessian.ux - ad.hux).amax() < 1e-8 * (1.0 + ad.hux.amax()));
            assert!((own.hessian.uu - ad.huu).amax() < 1e-8 * (1.0 + ad.huu.amax()));
        }
    }

    /// Whether the problem offers its own dynamics derivatives (the built-in problems do,
    /// for either rule, from the model's discretisation).
    fn dynamics_hook_expected<P: Ocp<3, 2>>(p: &P) -> bool {
        p.dynamics_derivatives(0, &[0.0; 3], &[0.0; 2], &[0.0; 3])
            .is_some()
    }

    #[test]
    fn built_in_problems_have_dynamics_derivatives_for_both_rules() {
        assert!(dynamics_hook_expected(&tracking(Integrator::Euler)));
        assert!(dynamics_hook_expected(&tracking(Integrator::Rk4)));
    }

    fn tracking(integrator: Integrator) -> TrackingOcp<Discretized<Unicycle>, 3, 2> {
        let model = Discretized::new(Unicycle, 0.1, integrator);
        let mut ocp = TrackingOcp::new(
            model,
            5,
            [3.5, 3.5, 0.0],
            [0.1, 0.0],
            [1.0, 5.0, 0.5],
            [0.05, 0.05],
        );
        ocp.terminal_weight = [1.0, 2.0, 3.0];
        ocp
    }

    fn estimation(integrator: Integrator) -> EstimationOcp<Unicycle, RangeBearing, 3, 2> {
        let model = Discretized::new(Unicycle, 0.1, integrator);
        let mut ocp = EstimationOcp::new(
            model,
            RangeBearing::default(),
            &[1000.0, 38.2],
            [1000.0, 38.2],
        )
        .unwrap();
        let ys = [1.0, 0.7, 1.1, 0.8, -1.2, 3.1];
        ocp.set_window(&ys, &[true; 6], &[[0.3, 0.1], [0.4, -0.2]])
            .unwrap();
        ocp.arrival = Some(([0.5, 0.6, 0.1], [10.0, 10.0, 5.0]));
        ocp.state_bounds = Bounds::free();
        ocp
    }

    #[test]
    fn tracking_derivatives_match_finite_differences() {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let p = tracking(integrator);
            check(&p, 0, [0.3, -0.2, 0.4], [0.5, 0.2], [1.5, -2.0, 0.7]);
            check(&p, 3, [-1.0, 2.0, 3.0], [-0.4, 0.7], [-0.3, 0.2, 4.0]);
        }
    }

    #[test]
    fn estimation_derivatives_match_finite_differences() {
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let p = estimation(integrator);
            check(&p, 0, [0.6, 0.5, 0.2], [0.3, 0.1], [2.0, -1.0, 0.5]);
            check(&p, 1, [0.8, 0.7, -0.3], [0.2, -0.1], [0.1, 0.2, 0.3]);
        }
    }

    #[test]
    fn estimation_terminal_derivatives_match_automatic_differentiation() {
        let p = estimation(Integrator::Euler);
        let x = [-1.1, 0.05, 0.3];
        let mut own = CostDerivatives::<3, 2>::default();
        assert!(p.terminal_cost_derivatives(&x, &mut own));
        let (value, g, h) = second_order_x(&TerminalCost::<_, 2> { problem: &p }, &x);
        assert!((own.value - value).abs() < 1e-9);
        assert!((own.grad_x - g).amax() < 1e-8);
        assert!((own.hessian.xx - h).amax() < 1e-6);
    }
}
