//! Mehrotra's adaptive barrier parameter (IPOPT's `mu_strategy adaptive` with the probing
//! oracle): the affine step's complementarity chooses `mu`, and a KKT-error test falls back
//! to the monotone rule when the free `mu` stops making progress.

use super::bounds::BoxBlock;
use super::kkt::path_condensed;
use super::*;

/// How many past KKT errors the progress test compares against (IPOPT's
/// `adaptive_mu_kkterror_red_iters`).
const REFS: usize = 4;
/// Required reduction against the worst remembered error (`adaptive_mu_kkterror_red_fact`).
const PROGRESS: f64 = 0.9999;
/// The monotone phase starts from this fraction of the average complementarity
/// (`adaptive_mu_monotone_init_factor`).
const MONOTONE_INIT: f64 = 0.8;
/// Largest centring factor of the probing rule (`sigma_max`).
const SIGMA_MAX: f64 = 100.0;
/// `mu` never exceeds this multiple of the first average complementarity (`mu_max_fact`),
/// nor the starting `mu`.
const MU_MAX_FACTOR: f64 = 1e3;

/// The state of the adaptive rule over one solve.
#[derive(Debug, Clone, Copy)]
pub(super) struct Adaptive {
    /// Whether `mu` is free (chosen by the probing rule) rather than fixed (monotone).
    free: bool,
    /// The last accepted KKT errors, newest at `next - 1` (ring buffer).
    refs: [f64; REFS],
    count: usize,
    next: usize,
    /// Upper limit of `mu`, set at the first iteration.
    mu_max: f64,
}

impl Adaptive {
    /// The free mode, with no history.
    pub(super) fn new() -> Self {
        Self {
            free: true,
            refs: [0.0; REFS],
            count: 0,
            next: 0,
            mu_max: f64::NAN,
        }
    }

    /// Whether `error` improves on the worst remembered one (always, until the history is
    /// full).
    fn progress(&self, error: f64) -> bool {
        self.count < REFS || error <= PROGRESS * self.refs.iter().fold(0.0, |a: f64, &b| a.max(b))
    }

    fn remember(&mut self, error: f64) {
        self.refs[self.next] = error;
        self.next = (self.next + 1) % REFS;
        self.count = (self.count + 1).min(REFS);
    }
}

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// One adaptive barrier update and the Newton step for it. Returns the new `mu` and the
    /// regularisation, or `None` when no regularisation gives the right inertia.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn adaptive_step(
        &mut self,
        state: &mut Adaptive,
        res: &Residuals,
        mu: f64,
        mu_min: f64,
        n: usize,
        free: bool,
        fallback: bool,
        info: &mut SolveInfo,
    ) -> Option<(f64, f64)> {
        let error = res.error();
        let (average, _) = self.complementarity_after(n, 0.0, 0.0);
        if state.mu_max.is_nan() {
            // Never above the starting mu: a warm start's average complementarity (about
            // 6e-5 in the seed loop) is far above its 1e-6, and a free mu that rises to it
            // costs iterations (measured in the seed, dynamic, car and landmarks loops).
            state.mu_max = (MU_MAX_FACTOR * average).min(mu).max(mu_min);
        }
        if !state.free && res.error_at(mu) <= KAPPA_EPSILON * mu {
            // The monotone phase solved its barrier subproblem: free again, judged from here.
            state.free = true;
            state.count = 0;
            state.next = 0;
        }
        if state.free && !state.progress(error) {
            state.free = false;
            let fixed = mu_min.max((MONOTONE_INIT * average).min(state.mu_max));
            if fixed != mu {
                self.filter.clear();
            }
            let delta = self.newton_step(n, fixed, free, fallback, info)?;
            return Some((fixed, delta));
        }
        if !state.free {
            let delta = self.newton_step(n, mu, free, fallback, info)?;
            return Some((mu, delta));
        }
        state.remember(error);
        // The affine step (mu = 0) and how far it could go to the boundary.
        let delta = self.newton_step(n, 0.0, free, fallback, info)?;
        let affine = self.directions(n, 0.0, 1.0);
        let (_, after) = self.complementarity_after(n, affine.alpha_primal, affine.alpha_dual);
        let next = if average > 0.0 {
            let sigma = (after / average).powi(3).min(SIGMA_MAX);
            (sigma * average).clamp(mu_min, state.mu_max)
        } else {
            mu_min
        };
        if next != mu {
            self.filter.clear();
        }
        self.condense_gradient(n, next);
        if !backward_vector(&mut self.stages, n) {
            return None;
        }
        forward(&mut self.stages, n, free);
        Some((next, delta))
    }

    /// The average complementarity product now and after the primal step `ap` and dual
    /// step `ad` along the directions in the workspace.
    fn complementarity_after(&self, n: usize, ap: f64, ad: f64) -> (f64, f64) {
        let m = self.num_path;
        let rho = self.settings.path_penalty;
        let it = &self.iterate;
        let (mut now, mut after, mut count) = (0.0, 0.0, 0usize);
        let mut push = |d: f64, dd: f64, z: f64, dz: f64| {
            now += d * z;
            after += (d + ap * dd) * (z + ad * dz);
            count += 1;
        };
        for k in 0..=n {
            let st = &self.stages[k];
            if st.bounded_x {
                let block = BoxBlock {
                    lo: &st.lo_x,
                    hi: &st.hi_x,
                    value: &it.x[k],
                    zl: &it.zl_x[k],
                    zu: &it.zu_x[k],
                };
                block.with_steps(&st.dx, (&st.dzl_x, &st.dzu_x), &mut push);
            }
            if k < n && st.bounded_u {
                let block = BoxBlock {
                    lo: &st.lo_u,
                    hi: &st.hi_u,
                    value: &it.u[k],
                    zl: &it.zl_u[k],
                    zu: &it.zu_u[k],
                };
                block.with_steps(&st.du, (&st.dzl_u, &st.dzu_u), &mut push);
            }
        }
        for j in 0..(n + 1) * m {
            let dz = self.path.dz[j];
            push(it.s[j], self.path.ds[j], it.z[j], dz);
            if rho.is_finite() {
                push(it.e[j], self.path.de[j], rho - it.z[j], -dz);
            }
        }
        if count == 0 {
            (0.0, 0.0)
        } else {
            (now / count as f64, after / count as f64)
        }
    }

    /// The condensed gradients for barrier parameter `mu`, the Hessian blocks left as they
    /// are (they do not depend on `mu`).
    fn condense_gradient(&mut self, n: usize, mu: f64) {
        let m = self.num_path;
        let it = &self.iterate;
        for k in 0..=n {
            let st = &mut self.stages[k];
            st.qv = st.grad_x;
            st.rv = st.grad_u;
            // The barrier gradient `mu (1/d_hi - 1/d_lo)`; its Hessian terms do not depend
            // on `mu` and stay as condensed.
            if st.bounded_x {
                st.qv += (st.inv_hi_x - st.inv_lo_x) * mu;
            }
            if k < n && st.bounded_u {
                st.rv += (st.inv_hi_u - st.inv_lo_u) * mu;
            }
            for i in 0..m {
                let j = k * m + i;
                let (_, weight) = path_condensed(&self.path, it, j, self.settings.path_penalty, mu);
                st.qv += self.path.gx[j] * weight;
                if k < n {
                    st.rv += self.path.gu[j] * weight;
                }
            }
        }
    }
}
