//! The KKT system: residual norms with IPOPT's scaling, the barrier terms condensed into
//! the stage blocks, the inertia-correcting factorisation, and the dual and slack steps
//! derived from the primal step.

use super::*;

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// Infinity norms of the KKT residuals for barrier parameter `mu`, with IPOPT's scaling.
    pub(super) fn residuals(&self, n: usize, free: bool) -> Residuals {
        let m = self.num_path;
        let rho = self.settings.path_penalty;
        let it = &self.iterate;
        let mut stat = 0.0_f64;
        let mut feas = 0.0_f64;
        let mut pmin = f64::INFINITY;
        let mut pmax = f64::NEG_INFINITY;
        let mut product = |p: f64| {
            pmin = pmin.min(p);
            pmax = pmax.max(p);
        };
        let mut mult_sum = 0.0;
        let mut mult_count = 0usize;
        let mut bound_sum = 0.0;
        let mut bound_count = 0usize;
        for k in 0..=n {
            let st = &self.stages[k];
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
                product(it.s[j] * it.z[j]);
                if rho.is_finite() {
                    product(it.e[j] * (rho - it.z[j]));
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
            for i in 0..NX {
                if st.lo_x[i].is_finite() {
                    product((it.x[k][i] - st.lo_x[i]) * it.zl_x[k][i]);
                    bound_sum += it.zl_x[k][i];
                    bound_count += 1;
                }
                if st.hi_x[i].is_finite() {
                    product((st.hi_x[i] - it.x[k][i]) * it.zu_x[k][i]);
                    bound_sum += it.zu_x[k][i];
                    bound_count += 1;
                }
            }
            if k < n {
                for i in 0..NU {
                    if st.lo_u[i].is_finite() {
                        product((it.u[k][i] - st.lo_u[i]) * it.zl_u[k][i]);
                        bound_sum += it.zl_u[k][i];
                        bound_count += 1;
                    }
                    if st.hi_u[i].is_finite() {
                        product((st.hi_u[i] - it.u[k][i]) * it.zu_u[k][i]);
                        bound_sum += it.zu_u[k][i];
                        bound_count += 1;
                    }
                }
            }
        }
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
            for i in 0..NX {
                if st.lo_x[i].is_finite() {
                    let d = it.x[k][i] - st.lo_x[i];
                    st.qq[(i, i)] += it.zl_x[k][i] / d;
                    st.qv[i] -= mu / d;
                }
                if st.hi_x[i].is_finite() {
                    let d = st.hi_x[i] - it.x[k][i];
                    st.qq[(i, i)] += it.zu_x[k][i] / d;
                    st.qv[i] += mu / d;
                }
            }
            if k < n {
                for i in 0..NU {
                    if st.lo_u[i].is_finite() {
                        let d = it.u[k][i] - st.lo_u[i];
                        st.rr[(i, i)] += it.zl_u[k][i] / d;
                        st.rv[i] -= mu / d;
                    }
                    if st.hi_u[i].is_finite() {
                        let d = st.hi_u[i] - it.u[k][i];
                        st.rr[(i, i)] += it.zu_u[k][i] / d;
                        st.rv[i] += mu / d;
                    }
                }
            }
            for i in 0..m {
                let j = k * m + i;
                let (sigma, corrected) = elastic_terms(
                    self.path.g[j],
                    it.s[j],
                    it.e[j],
                    it.z[j],
                    self.settings.path_penalty,
                    mu,
                );
                let gx = self.path.gx[j];
                let gu = self.path.gu[j];
                let weight = it.z[j] + sigma * corrected;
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
        let mut out = Directions {
            alpha_primal: 1.0,
            alpha_dual: 1.0,
            slope: 0.0,
            step_norm: 0.0,
        };
        let limit = |a: &mut f64, value: f64, step: f64| {
            if step < 0.0 {
                *a = a.min(-tau * value / step);
            }
        };
        for k in 0..=n {
            let st = &mut self.stages[k];
            out.slope += st.grad_x.dot(&st.dx);
            out.step_norm = out.step_norm.max(st.dx.amax());
            for i in 0..NX {
                let dx = st.dx[i];
                st.dzl_x[i] = 0.0;
                st.dzu_x[i] = 0.0;
                if st.lo_x[i].is_finite() {
                    let d = it.x[k][i] - st.lo_x[i];
                    let z = it.zl_x[k][i];
                    st.dzl_x[i] = mu / d - z - z / d * dx;
                    out.slope -= mu * dx / d;
                    limit(&mut out.alpha_primal, d, dx);
                    limit(&mut out.alpha_dual, z, st.dzl_x[i]);
                }
                if st.hi_x[i].is_finite() {
                    let d = st.hi_x[i] - it.x[k][i];
                    let z = it.zu_x[k][i];
                    st.dzu_x[i] = mu / d - z + z / d * dx;
                    out.slope += mu * dx / d;
                    limit(&mut out.alpha_primal, d, -dx);
                    limit(&mut out.alpha_dual, z, st.dzu_x[i]);
                }
            }
            for i in 0..NU {
                st.dzl_u[i] = 0.0;
                st.dzu_u[i] = 0.0;
            }
            if k < n {
                out.slope += st.grad_u.dot(&st.du);
                out.step_norm = out.step_norm.max(st.du.amax());
                for i in 0..NU {
                    let du = st.du[i];
                    if st.lo_u[i].is_finite() {
                        let d = it.u[k][i] - st.lo_u[i];
                        let z = it.zl_u[k][i];
                        st.dzl_u[i] = mu / d - z - z / d * du;
                        out.slope -= mu * du / d;
                        limit(&mut out.alpha_primal, d, du);
                        limit(&mut out.alpha_dual, z, st.dzl_u[i]);
                    }
                    if st.hi_u[i].is_finite() {
                        let d = st.hi_u[i] - it.u[k][i];
                        let z = it.zu_u[k][i];
                        st.dzu_u[i] = mu / d - z + z / d * du;
                        out.slope += mu * du / d;
                        limit(&mut out.alpha_primal, d, -du);
                        limit(&mut out.alpha_dual, z, st.dzu_u[i]);
                    }
                }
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
                limit(&mut out.alpha_primal, s, ds);
                limit(&mut out.alpha_dual, z, dz);
                if rho.is_finite() {
                    let de = mu / (rho - z) - e + e * dz / (rho - z);
                    self.path.de[j] = de;
                    out.slope += (rho - mu / e) * de;
                    limit(&mut out.alpha_primal, e, de);
                    limit(&mut out.alpha_dual, rho - z, -dz);
                } else {
                    self.path.de[j] = 0.0;
                }
            }
        }
        out
    }
}
