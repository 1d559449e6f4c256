//! The KKT system: residual norms with IPOPT's scaling, the barrier terms condensed into
//! the stage blocks, the inertia-correcting factorisation, and the dual and slack steps
//! derived from the primal step.

use super::bounds::{BoxBlock, Inverses, Products, StepLimits};
use super::*;

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// Infinity norms of the KKT residuals for barrier parameter `mu`, with IPOPT's scaling;
    /// on the way, the inverse distances to the bounds that condensing and the direction
    /// pass share.
    pub(super) fn residuals(&mut self, n: usize, free: bool) -> Residuals {
        let m = self.num_path;
        let rho = self.settings.path_penalty;
        let it = &self.iterate;
        let mut stat = 0.0_f64;
        let mut feas = 0.0_f64;
        let mut pmin = f64::INFINITY;
        let mut pmax = f64::NEG_INFINITY;
        let mut bounds = Products {
            product: |p: f64| {
                pmin = pmin.min(p);
                pmax = pmax.max(p);
            },
            sum: 0.0,
            count: 0,
        };
        let mut mult_sum = 0.0;
        let mut mult_count = 0usize;
        for k in 0..=n {
            let st = &mut self.stages[k];
            let mut rx = st.grad_x - it.zl_x[k] + it.zu_x[k] - it.lam[k];
            let mut ru = st.grad_u;
            if k < n {
                rx += st.a.transpose() * it.lam[k + 1];
                ru += st.b.transpose() * it.lam[k + 1] - it.zl_u[k] + it.zu_u[k];
                feas = feas.max(st.c.amax());
                mult_sum += it.lam[k + 1].lp_norm(1);
                mult_count += NX;
            }
            for i in 0..m {
                let j = k * m + i;
                rx += self.path.gx[j] * it.z[j];
                ru += self.path.gu[j] * it.z[j];
                feas = feas.max((self.path.g[j] + it.s[j] - it.e[j]).abs());
                (bounds.product)(it.s[j] * it.z[j]);
                if rho.is_finite() {
                    (bounds.product)(it.e[j] * (rho - it.z[j]));
                }
                mult_sum += it.z[j].abs();
                mult_count += 1;
            }
            if k > 0 || free {
                stat = stat.max(rx.amax());
            }
            if k < n {
                stat = stat.max(ru.amax());
            }
            if st.bounded_x {
                let block = BoxBlock {
                    lo: &st.lo_x,
                    hi: &st.hi_x,
                    value: &it.x[k],
                    zl: &it.zl_x[k],
                    zu: &it.zu_x[k],
                };
                block.products(&mut bounds, &mut st.inv_lo_x, &mut st.inv_hi_x);
            }
            if k < n && st.bounded_u {
                let block = BoxBlock {
                    lo: &st.lo_u,
                    hi: &st.hi_u,
                    value: &it.u[k],
                    zl: &it.zl_u[k],
                    zu: &it.zu_u[k],
                };
                block.products(&mut bounds, &mut st.inv_lo_u, &mut st.inv_hi_u);
            }
        }
        let (bound_sum, bound_count) = (bounds.sum, bounds.count);
        let total = mult_sum + bound_sum;
        let count = (mult_count + bound_count).max(1);
        Residuals {
            stationarity: stat,
            feasibility: feas,
            complementarity: if pmax < pmin {
                0.0
            } else {
                pmax.abs().max(pmin.abs())
            },
            product_min: pmin,
            product_max: pmax,
            scale_dual: (total / count as f64).max(S_MAX) / S_MAX,
            scale_comp: (bound_sum / bound_count.max(1) as f64).max(S_MAX) / S_MAX,
        }
    }

    /// Condensed Newton blocks: Hessian plus barrier terms, gradient plus barrier gradient.
    pub(super) fn condense(&mut self, n: usize, mu: f64, _free: bool) {
        let m = self.num_path;
        let it = &self.iterate;
        for k in 0..=n {
            let st = &mut self.stages[k];
            st.qq = st.hxx;
            st.qv = st.grad_x;
            st.ss = st.hux;
            st.rr = st.huu;
            st.rv = st.grad_u;
            if st.bounded_x {
                let x_block = Inverses {
                    lo: &st.inv_lo_x,
                    hi: &st.inv_hi_x,
                    zl: &it.zl_x[k],
                    zu: &it.zu_x[k],
                };
                x_block.condense(mu, &mut st.qq, &mut st.qv);
            }
            if k < n && st.bounded_u {
                let u_block = Inverses {
                    lo: &st.inv_lo_u,
                    hi: &st.inv_hi_u,
                    zl: &it.zl_u[k],
                    zu: &it.zu_u[k],
                };
                u_block.condense(mu, &mut st.rr, &mut st.rv);
            }
            for i in 0..m {
                let j = k * m + i;
                let (sigma, weight) =
                    path_condensed(&self.path, it, j, self.settings.path_penalty, mu);
                let gx = self.path.gx[j];
                let gu = self.path.gu[j];
                st.qq += gx * gx.transpose() * sigma;
                st.qv += gx * weight;
                if k < n {
                    st.ss += gu * gx.transpose() * sigma;
                    st.rr += gu * gu.transpose() * sigma;
                    st.rv += gu * weight;
                }
            }
        }
    }

    /// Factorises the Newton system, regularising the Hessian until the inertia is right
    /// (IPOPT's heuristic). Returns the regularisation used, or `None` when none works.
    pub(super) fn factorize(&mut self, n: usize, free: bool, count: &mut usize) -> Option<f64> {
        *count += 1;
        if backward(&mut self.stages, n, 0.0, free) {
            return Some(0.0);
        }
        let mut delta = if self.delta_last == 0.0 {
            1e-4
        } else {
            (self.delta_last / 3.0).max(1e-20)
        };
        let growth = if self.delta_last == 0.0 { 100.0 } else { 8.0 };
        while delta <= 1e40 {
            *count += 1;
            if backward(&mut self.stages, n, delta, free) {
                self.delta_last = delta;
                return Some(delta);
            }
            delta *= growth;
        }
        None
    }

    /// From the primal step: the steps of the bound multipliers, path slacks and path
    /// multipliers, the fraction-to-the-boundary limits `(primal, dual)`, the directional
    /// derivative of the barrier objective, and the step's infinity norm, in one pass.
    pub(super) fn directions(&mut self, n: usize, mu: f64, tau: f64) -> Directions {
        let m = self.num_path;
        let rho = self.settings.path_penalty;
        let it = &self.iterate;
        let mut step_norm = 0.0_f64;
        let mut out = StepLimits {
            alpha_primal: 1.0,
            alpha_dual: 1.0,
            slope: 0.0,
            tau,
        };
        for k in 0..=n {
            let st = &mut self.stages[k];
            out.slope += st.grad_x.dot(&st.dx);
            step_norm = step_norm.max(st.dx.amax());
            if st.bounded_x {
                let x_block = Inverses {
                    lo: &st.inv_lo_x,
                    hi: &st.inv_hi_x,
                    zl: &it.zl_x[k],
                    zu: &it.zu_x[k],
                };
                x_block.directions(&st.dx, mu, &mut st.dzl_x, &mut st.dzu_x, &mut out);
            } else {
                st.dzl_x = SVector::zeros();
                st.dzu_x = SVector::zeros();
            }
            if k < n {
                out.slope += st.grad_u.dot(&st.du);
                step_norm = step_norm.max(st.du.amax());
            }
            if k < n && st.bounded_u {
                let u_block = Inverses {
                    lo: &st.inv_lo_u,
                    hi: &st.inv_hi_u,
                    zl: &it.zl_u[k],
                    zu: &it.zu_u[k],
                };
                u_block.directions(&st.du, mu, &mut st.dzl_u, &mut st.dzu_u, &mut out);
            } else {
                st.dzl_u = SVector::zeros();
                st.dzu_u = SVector::zeros();
            }
            for i in 0..m {
                let j = k * m + i;
                let gdw = self.path.gx[j].dot(&st.dx) + self.path.gu[j].dot(&st.du);
                let (s, e, z) = (it.s[j], it.e[j], it.z[j]);
                let (sigma, corrected) = elastic_terms(self.path.g[j], s, e, z, rho, mu);
                let dz = sigma * (gdw + corrected);
                let ds = mu / z - s - s / z * dz;
                self.path.dz[j] = dz;
                self.path.ds[j] = ds;
                out.slope -= mu * ds / s;
                StepLimits::limit(tau, &mut out.alpha_primal, s, ds);
                StepLimits::limit(tau, &mut out.alpha_dual, z, dz);
                if rho.is_finite() {
                    let de = mu / (rho - z) - e + e * dz / (rho - z);
                    self.path.de[j] = de;
                    out.slope += (rho - mu / e) * de;
                    StepLimits::limit(tau, &mut out.alpha_primal, e, de);
                    StepLimits::limit(tau, &mut out.alpha_dual, rho - z, -dz);
                } else {
                    self.path.de[j] = 0.0;
                }
            }
        }
        Directions {
            alpha_primal: out.alpha_primal,
            alpha_dual: out.alpha_dual,
            slope: out.slope,
            step_norm,
        }
    }
}

/// Path constraint `j`'s condensed barrier terms for `mu`: its curvature weight `sigma`
/// (for `g' sigma g` in the Hessian) and its gradient weight (for `g' weight`).
#[inline(always)]
pub(super) fn path_condensed<const NX: usize, const NU: usize>(
    path: &PathWork<NX, NU>,
    it: &Iterate<NX, NU>,
    j: usize,
    rho: f64,
    mu: f64,
) -> (f64, f64) {
    let (sigma, corrected) = elastic_terms(path.g[j], it.s[j], it.e[j], it.z[j], rho, mu);
    (sigma, it.z[j] + sigma * corrected)
}
