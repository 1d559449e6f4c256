//! Filter line-search quantities: the log-barrier sum, the barrier objective and
//! constraint violation of the current and trial points, and the accepted step.

use super::bounds::{log_distances, update_multipliers};
use super::*;

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// The sum of `ln(distance to bounds)` (and of `ln s`) at a primal point: the barrier
    /// term is `-mu` times it.
    pub(super) fn log_barrier(
        &self,
        n: usize,
        x: impl Fn(usize) -> SVector<f64, NX>,
        u: impl Fn(usize) -> SVector<f64, NU>,
        s: &[f64],
        e: &[f64],
    ) -> f64 {
        let mut log = LogSum::default();
        for k in 0..=n {
            let st = &self.stages[k];
            if st.bounded_x {
                log_distances(&st.lo_x, &st.hi_x, &x(k), &mut log);
            }
            if k < n && st.bounded_u {
                log_distances(&st.lo_u, &st.hi_u, &u(k), &mut log);
            }
        }
        for &sj in &s[..(n + 1) * self.num_path] {
            log.push(sj);
        }
        if self.settings.path_penalty.is_finite() {
            for &ej in &e[..(n + 1) * self.num_path] {
                log.push(ej);
            }
        }
        log.total()
    }

    /// Barrier objective and l1 constraint violation at the current iterate.
    pub(super) fn current_merit(&self, n: usize, mu: f64) -> (f64, f64) {
        if let Some(parts) = self.merit_cache {
            return (parts.cost - mu * parts.log_sum, parts.violation);
        }
        let m = self.num_path;
        let mut cost = 0.0;
        let mut viol = 0.0;
        for k in 0..=n {
            let st = &self.stages[k];
            cost += st.cost;
            if k < n {
                viol += st.c.lp_norm(1);
            }
        }
        let rho = self.settings.path_penalty;
        for j in 0..(n + 1) * m {
            viol += (self.path.g[j] + self.iterate.s[j] - self.iterate.e[j]).abs();
            if rho.is_finite() {
                cost += rho * self.iterate.e[j];
            }
        }
        let it = &self.iterate;
        let log = self.log_barrier(n, |k| it.x[k], |k| it.u[k], &it.s, &it.e);
        (cost - mu * log, viol)
    }

    /// Sets the trial point at step `alpha` and returns its barrier objective and l1
    /// constraint violation (infinite when not finite).
    ///
    /// With `derivatives` (only without path constraints) it evaluates the trial point's
    /// derivatives too, into the stage workspace, and records in `self.trial_eval` whether
    /// they are finite: the first trial point of a step is usually accepted, and its values
    /// are then the next iteration's, so evaluating it once for both saves a pass.
    pub(super) fn trial_merit<P: Ocp<NX, NU>>(
        &mut self,
        problem: &P,
        n: usize,
        alpha: f64,
        mu: f64,
        derivatives: bool,
    ) -> (f64, f64) {
        let m = self.num_path;
        for k in 0..=n {
            let st = &mut self.stages[k];
            st.x_trial = self.iterate.x[k] + st.dx * alpha;
            if k < n {
                st.u_trial = self.iterate.u[k] + st.du * alpha;
            }
        }
        if derivatives && m == 0 {
            let finite = self.evaluate(problem, n, self.settings.hessian, Point::Trial(alpha));
            self.trial_eval = Some(finite);
            let mut cost = 0.0;
            let mut viol = 0.0;
            for st in &self.stages[..n] {
                cost += st.cost;
                viol += st.c.lp_norm(1);
            }
            cost += self.stages[n].cost;
            return self.trial_parts(n, mu, cost, viol);
        }
        self.trial_eval = None;
        let rho = self.settings.path_penalty;
        let mut cost = 0.0;
        for j in 0..(n + 1) * m {
            self.path.s_trial[j] = self.iterate.s[j] + self.path.ds[j] * alpha;
            self.path.e_trial[j] = self.iterate.e[j] + self.path.de[j] * alpha;
            if rho.is_finite() {
                cost += rho * self.path.e_trial[j];
            }
        }
        let mut viol = 0.0;
        let mut g = [0.0; MAX_PATH_CONSTRAINTS];
        for k in 0..=n {
            let x: [f64; NX] = self.stages[k].x_trial.into();
            if k < n {
                let u: [f64; NU] = self.stages[k].u_trial.into();
                cost += problem.stage_cost(k, &x, &u);
                let f = problem.dynamics(k, &x, &u);
                let next = &self.stages[k + 1].x_trial;
                for i in 0..NX {
                    viol += (f[i] - next[i]).abs();
                }
                problem.path_constraints(k, &x, Some(&u), &mut g[..m]);
            } else {
                cost += problem.terminal_cost(&x);
                problem.path_constraints(k, &x, None, &mut g[..m]);
            }
            for i in 0..m {
                viol += (g[i] + self.path.s_trial[k * m + i] - self.path.e_trial[k * m + i]).abs();
            }
        }
        self.trial_parts(n, mu, cost, viol)
    }

    /// The trial point's barrier objective and violation from its cost and violation
    /// (infinite when not finite), remembered in `last_trial`.
    fn trial_parts(&mut self, n: usize, mu: f64, cost: f64, viol: f64) -> (f64, f64) {
        let stages = &self.stages;
        let log = self.log_barrier(
            n,
            |k| stages[k].x_trial,
            |k| stages[k].u_trial,
            &self.path.s_trial,
            &self.path.e_trial,
        );
        self.last_trial = MeritParts {
            cost,
            log_sum: log,
            violation: viol,
        };
        let phi = cost - mu * log;
        if phi.is_nan() || viol.is_nan() {
            (f64::INFINITY, f64::INFINITY)
        } else {
            (phi, viol)
        }
    }

    /// Moves to the trial point (primal step `alpha`, costates likewise, bound and path
    /// multipliers with `alpha_dual`) and keeps multipliers near their barrier values.
    pub(super) fn accept(&mut self, n: usize, alpha: f64, alpha_dual: f64, mu: f64) -> f64 {
        let mut primal_norm = 0.0_f64;
        let m = self.num_path;
        let it = &mut self.iterate;
        // `z.min(KAPPA_SIGMA * mu / d).max(mu / (KAPPA_SIGMA * d))`, decided by products,
        // so that its two divisions per bound are spent only where the safeguard binds
        // (the seed run's pass: 13.5 M -> 9.4 M instructions). A NaN `z` still comes out
        // as the upper limit.
        let (upper, lower) = (KAPPA_SIGMA * mu, mu / KAPPA_SIGMA);
        let clamp = |z: f64, d: f64| -> f64 {
            let p = z * d;
            if p >= lower && p <= upper {
                z
            } else if p < lower {
                mu / (KAPPA_SIGMA * d)
            } else {
                upper / d
            }
        };
        for k in 0..=n {
            let st = &self.stages[k];
            it.x[k] += st.dx * alpha;
            primal_norm = primal_norm.max(it.x[k].amax());
            let lam = it.lam[k];
            it.lam[k] = lam + (st.lam_new - lam) * alpha;
            if st.bounded_x {
                update_multipliers(
                    &st.lo_x,
                    &st.hi_x,
                    &it.x[k],
                    (&mut it.zl_x[k], &mut it.zu_x[k]),
                    (&st.dzl_x, &st.dzu_x),
                    alpha_dual,
                    clamp,
                );
            }
            if k < n {
                it.u[k] += st.du * alpha;
                primal_norm = primal_norm.max(it.u[k].amax());
            }
            if k < n && st.bounded_u {
                update_multipliers(
                    &st.lo_u,
                    &st.hi_u,
                    &it.u[k],
                    (&mut it.zl_u[k], &mut it.zu_u[k]),
                    (&st.dzl_u, &st.dzu_u),
                    alpha_dual,
                    clamp,
                );
            }
        }
        let rho = self.settings.path_penalty;
        for j in 0..(n + 1) * m {
            it.s[j] += alpha * self.path.ds[j];
            let mut z = clamp(it.z[j] + alpha_dual * self.path.dz[j], it.s[j]);
            if rho.is_finite() {
                it.e[j] += alpha * self.path.de[j];
                // The same safeguard for the elastic slack's multiplier rho - z.
                z = rho - clamp(rho - z, it.e[j]);
                z = z.clamp(f64::MIN_POSITIVE, rho * (1.0 - f64::EPSILON));
            }
            it.z[j] = z;
        }
        primal_norm
    }

    /// Filter line search (Waechter & Biegler 2006) along the step in the workspace: a
    /// trial point is acceptable when it reduces the constraint violation or the barrier
    /// objective enough and is not dominated by an earlier iterate. Leaves the last trial
    /// point in the workspace.
    pub(super) fn line_search<P: Ocp<NX, NU>>(
        &mut self,
        problem: &P,
        n: usize,
        mu: f64,
        dirs: &Directions,
        limits: &mut FilterLimits,
        info: &mut SolveInfo,
    ) -> LineStep {
        // Filter line search (Waechter & Biegler 2006): a trial point is acceptable when it
        // reduces the constraint violation or the barrier objective enough and is not
        // dominated by an earlier iterate.
        let (phi0, theta0) = self.current_merit(n, mu);
        if limits.theta_max.is_nan() {
            limits.theta_max = 1e4 * theta0.max(1.0);
            limits.theta_min = 1e-4 * theta0.max(1.0);
        }
        let slope = dirs.slope;
        let mut alpha = dirs.alpha_primal;
        let mut accepted = false;
        let mut f_type = false;
        let slack = 10.0 * f64::EPSILON * phi0.abs().max(1.0);
        // The barrier objective's round-off: a sum of many stage terms, each rounded.
        let noise = ROUNDOFF * f64::EPSILON * phi0.abs().max(1.0);
        let theta_noise = theta0.max(1e-8 * limits.theta_min);
        let mut first = false;
        for trial in 0..MAX_BACKTRACKS {
            info.line_search_trials += 1;
            let derivatives = trial == 0 && self.speculate;
            let (phi, theta) = self.trial_merit(problem, n, alpha, mu, derivatives);
            first = trial == 0;
            if trial == 0
                && (alpha * slope).abs() <= noise
                && phi <= phi0 + noise
                && theta <= theta_noise
            {
                // The step's predicted change of the merit is below its round-off, so the
                // filter would judge noise: backtracking then cuts the primal step while
                // the multipliers take their full step, and the mismatch leaves a
                // stationarity error that later steps, judged on noise too, cannot remove
                // (a warm MHE whose newest control starts a hair inside a weakly active
                // bound stalled so at the barrier floor). Take the Newton step.
                accepted = true;
                f_type = true;
                break;
            }
            let in_filter = theta > limits.theta_max
                || self.filter.iter().any(|&(tj, pj)| {
                    theta >= (1.0 - GAMMA_THETA) * tj && phi >= pj - GAMMA_PHI * tj
                });
            if phi.is_finite() && theta.is_finite() && !in_filter {
                let switching = slope < 0.0
                    && alpha * (-slope).powf(S_PHI) > DELTA_SWITCH * theta0.powf(S_THETA);
                if theta0 <= limits.theta_min && switching {
                    if phi <= phi0 + ARMIJO * alpha * slope + slack {
                        accepted = true;
                        f_type = true;
                        break;
                    }
                } else if theta <= (1.0 - GAMMA_THETA) * theta0
                    || phi <= phi0 - GAMMA_PHI * theta0 + slack
                {
                    accepted = true;
                    break;
                }
            }
            alpha *= 0.5;
        }
        if accepted && !f_type {
            self.filter
                .push(((1.0 - GAMMA_THETA) * theta0, phi0 - GAMMA_PHI * theta0));
        }
        if !accepted {
            // Keep the last (tiny) trial point only if it is finite.
            let (phi, theta) = self.trial_merit(problem, n, alpha, mu, false);
            if !phi.is_finite() || !theta.is_finite() {
                alpha = 0.0;
            }
        }
        // Derivatives at the first trial point pay off while first trial points are
        // accepted; after a backtrack the next first trial is evaluated for values only.
        let first = accepted && first;
        self.speculate = first;
        self.evaluated = if first { self.trial_eval.take() } else { None };
        LineStep {
            alpha,
            accepted,
            f_type,
        }
    }
}
