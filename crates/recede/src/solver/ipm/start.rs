//! Starting point of a solve: bounds loaded and checked, primal variables pushed inside
//! them, bound multipliers, path slacks and multipliers for a cold or a warm start.

use super::*;

/// What the loop starts from.
#[derive(Debug, Clone, Copy)]
pub(super) struct Begin {
    /// The horizon.
    pub n: usize,
    /// Whether the first state is free (no fixed initial state).
    pub free: bool,
    /// Whether the iterate carried duals from an earlier solve.
    pub warm: bool,
    /// The initial barrier parameter.
    pub mu: f64,
}

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// Checks the problem against the workspace, loads its bounds, fixes the first state,
    /// and sets the starting point (primal push, duals, barrier parameter).
    pub(super) fn prepare<P: Ocp<NX, NU>>(&mut self, problem: &P) -> Result<Begin, SolveStatus> {
        let n = problem.horizon();
        if n == 0 || n > self.capacity || problem.num_path_constraints() != self.num_path {
            return Err(SolveStatus::InvalidProblem);
        }
        if n > self.iterate.horizon {
            self.iterate.resize(n);
        } else {
            self.iterate.horizon = n;
        }
        let fixed = problem.fixed_initial_state();
        self.load_bounds(problem, n, fixed.is_some())?;
        if let Some(x0) = fixed {
            if x0.iter().any(|v| !v.is_finite()) {
                return Err(SolveStatus::NonFinite);
            }
            self.iterate.x[0] = x0.into();
        }
        self.iterate.lam[0] = SVector::zeros();
        let it = &self.iterate;
        if it.x[..=n].iter().any(|v| v.iter().any(|e| !e.is_finite()))
            || it.u[..n].iter().any(|v| v.iter().any(|e| !e.is_finite()))
        {
            return Err(SolveStatus::NonFinite);
        }
        let warm = self.iterate.has_duals;
        if !warm {
            // A cold start learns its regularisation afresh.
            self.delta_last = 0.0;
        }
        let (push, mu) = if warm {
            (self.settings.warm_bound_push, self.settings.warm_mu_init)
        } else {
            (self.settings.bound_push, self.settings.mu_init)
        };
        self.push_into_interior(n, push);
        self.initialize_duals(problem, n, warm, push);
        self.filter.clear();
        self.merit_cache = None;
        self.speculate = true;
        self.evaluated = None;
        Ok(Begin {
            n,
            free: fixed.is_none(),
            warm,
            mu,
        })
    }

    /// Copies the problem's bounds into the workspace and checks them.
    pub(super) fn load_bounds<P: Ocp<NX, NU>>(
        &mut self,
        problem: &P,
        n: usize,
        fixed: bool,
    ) -> Result<(), SolveStatus> {
        for k in 0..=n {
            let st = &mut self.stages[k];
            if k == 0 && fixed {
                st.lo_x = SVector::repeat(f64::NEG_INFINITY);
                st.hi_x = SVector::repeat(f64::INFINITY);
            } else {
                let b = problem.state_bounds(k);
                st.lo_x = b.lower.into();
                st.hi_x = b.upper.into();
            }
            if k < n {
                let b = problem.control_bounds(k);
                st.lo_u = b.lower.into();
                st.hi_u = b.upper.into();
            } else {
                st.lo_u = SVector::repeat(f64::NEG_INFINITY);
                st.hi_u = SVector::repeat(f64::INFINITY);
            }
            let finite = |v: &f64| v.is_finite();
            st.bounded_x = st.lo_x.iter().chain(st.hi_x.iter()).any(finite);
            st.bounded_u = st.lo_u.iter().chain(st.hi_u.iter()).any(finite);
            st.inv_lo_x = SVector::zeros();
            st.inv_hi_x = SVector::zeros();
            st.inv_lo_u = SVector::zeros();
            st.inv_hi_u = SVector::zeros();
            let pairs = st
                .lo_x
                .iter()
                .zip(st.hi_x.iter())
                .chain(st.lo_u.iter().zip(st.hi_u.iter()));
            for (lo, hi) in pairs {
                if lo.is_nan() || hi.is_nan() {
                    return Err(SolveStatus::NonFinite);
                }
                if lo > hi || *lo == f64::INFINITY || *hi == f64::NEG_INFINITY {
                    return Err(SolveStatus::InvalidProblem);
                }
            }
        }
        Ok(())
    }

    /// Moves each primal variable strictly inside its bounds (IPOPT's bound push).
    pub(super) fn push_into_interior(&mut self, n: usize, push: f64) {
        fn project(v: &mut f64, lo: f64, hi: f64, push: f64) {
            if lo == hi {
                *v = lo;
                return;
            }
            let width = hi - lo;
            let pl = (push * lo.abs().max(1.0)).min(push * width);
            let pu = (push * hi.abs().max(1.0)).min(push * width);
            if lo.is_finite() && *v < lo + pl {
                *v = lo + pl;
            }
            if hi.is_finite() && *v > hi - pu {
                *v = hi - pu;
            }
        }
        for k in 0..=n {
            let st = &self.stages[k];
            let (lo_x, hi_x, lo_u, hi_u) = (st.lo_x, st.hi_x, st.lo_u, st.hi_u);
            for i in 0..NX {
                project(&mut self.iterate.x[k][i], lo_x[i], hi_x[i], push);
            }
            if k < n {
                for i in 0..NU {
                    project(&mut self.iterate.u[k][i], lo_u[i], hi_u[i], push);
                }
            }
        }
    }

    /// Bound multipliers, path slacks and multipliers for a cold or a warm start.
    pub(super) fn initialize_duals<P: Ocp<NX, NU>>(
        &mut self,
        problem: &P,
        n: usize,
        warm: bool,
        push: f64,
    ) {
        let floor = self.settings.warm_multiplier_floor;
        let init = |lo: f64, z: f64| -> f64 {
            if !lo.is_finite() {
                0.0
            } else if warm {
                z.max(floor)
            } else {
                1.0
            }
        };
        for k in 0..=n {
            let st = &self.stages[k];
            for i in 0..NX {
                self.iterate.zl_x[k][i] = init(st.lo_x[i], self.iterate.zl_x[k][i]);
                self.iterate.zu_x[k][i] = init(st.hi_x[i], self.iterate.zu_x[k][i]);
            }
            if k < n {
                for i in 0..NU {
                    self.iterate.zl_u[k][i] = init(st.lo_u[i], self.iterate.zl_u[k][i]);
                    self.iterate.zu_u[k][i] = init(st.hi_u[i], self.iterate.zu_u[k][i]);
                }
            }
            if !warm {
                self.iterate.lam[k] = SVector::zeros();
            }
        }
        let m = self.num_path;
        if m == 0 {
            return;
        }
        let rho = self.settings.path_penalty;
        let elastic = rho.is_finite();
        let mut g = [0.0; MAX_PATH_CONSTRAINTS];
        for k in 0..=n {
            let x = self.iterate.state(k);
            if k < n {
                problem.path_constraints(k, &x, Some(&self.iterate.control(k)), &mut g[..m]);
            } else {
                problem.path_constraints(k, &x, None, &mut g[..m]);
            }
            for i in 0..m {
                let j = k * m + i;
                let s_needed = (-g[i]).max(push * g[i].abs().max(1.0));
                let it = &mut self.iterate;
                if !warm || !it.s[j].is_finite() || it.s[j] <= 0.0 {
                    it.s[j] = if s_needed.is_finite() { s_needed } else { 1.0 };
                    it.z[j] = 1.0_f64.min(0.5 * rho);
                    // The elastic slack takes up what the constraint violates now.
                    it.e[j] = if elastic {
                        (g[i] + it.s[j]).max(push)
                    } else {
                        0.0
                    };
                } else {
                    it.s[j] = it.s[j].max(push.min(s_needed));
                    it.z[j] = it.z[j].max(floor).min(0.5 * rho);
                    it.e[j] = if elastic { it.e[j].max(push) } else { 0.0 };
                }
            }
        }
    }
}
