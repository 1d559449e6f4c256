//! The interior-point iteration: evaluation, KKT residuals, barrier update, Newton step by
//! Riccati recursion, fraction-to-the-boundary rule and merit line search.

use super::derivatives::{
    constraint_jacobians, second_order, second_order_x, stage_first_order, stage_second_order,
    ConstraintLagrangian, StageCost, StageDerivatives, TerminalCost, TerminalLagrangian,
};
use super::riccati::{backward, forward, StageWork};
use super::{
    HessianMode, Iterate, KktResiduals, SettingsError, SolveInfo, SolveStatus, SolverSettings,
};
use crate::ocp::{CostDerivatives, Ocp, StageHessian, MAX_PATH_CONSTRAINTS};
use nalgebra::{SMatrix, SVector};
use std::time::Instant;

/// Multipliers are kept within this factor of their barrier values (IPOPT's kappa_Sigma).
const KAPPA_SIGMA: f64 = 1e10;
/// A barrier subproblem counts as solved when its error is below this multiple of mu.
const KAPPA_EPSILON: f64 = 10.0;
/// Filter margins and switching-condition constants (IPOPT's defaults).
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_PHI: f64 = 1e-8;
const DELTA_SWITCH: f64 = 1.0;
const S_THETA: f64 = 1.1;
const S_PHI: f64 = 2.3;
/// Armijo constant of the line search.
const ARMIJO: f64 = 1e-4;
/// Backtracking steps before the line search gives up.
const MAX_BACKTRACKS: usize = 40;
/// Consecutive unproductive iterations before the solver reports that it is stuck.
const MAX_STALLS: usize = 4;
/// Scaling threshold of IPOPT's scaled optimality error.
const S_MAX: f64 = 100.0;

/// A sum of logarithms computed as the logarithm of running products: the barrier has
/// hundreds of terms and `ln` dominates its cost otherwise.
#[derive(Default)]
struct LogSum {
    product: Option<f64>,
    sum: f64,
}

impl LogSum {
    #[inline]
    fn push(&mut self, value: f64) {
        let p = self.product.unwrap_or(1.0) * value;
        if p > 1e-100 && p < 1e100 {
            self.product = Some(p);
        } else {
            // Flush before the product leaves the safe range (or carry a non-positive
            // value into the sum, where it becomes NaN or -inf and rejects the point).
            self.sum += p.ln();
            self.product = None;
        }
    }

    fn total(&self) -> f64 {
        self.sum + self.product.map_or(0.0, f64::ln)
    }
}

/// The condensing terms of one (elastic) path constraint `g + s - e = 0` with
/// multiplier `z`, `s z = mu`, `e (rho - z) = mu`: the weight `Sigma = 1 / (s/z + e/(rho-z))`
/// and the corrected residual `g + mu/z - mu/(rho - z)`, so that the multiplier step is
/// `dz = Sigma (G dw + corrected)`. With `rho` infinite (hard) they reduce to `z/s` and
/// `g + mu/z`.
#[inline]
fn elastic_terms(g: f64, s: f64, e: f64, z: f64, rho: f64, mu: f64) -> (f64, f64) {
    if rho.is_finite() {
        let rz = rho - z;
        (1.0 / (s / z + e / rz), g + mu / z - mu / rz)
    } else {
        (z / s, g + mu / z)
    }
}

/// Path-constraint data for all stages, `num_path` entries per stage.
#[derive(Debug, Clone)]
struct PathWork<const NX: usize, const NU: usize> {
    g: Vec<f64>,
    gx: Vec<SVector<f64, NX>>,
    gu: Vec<SVector<f64, NU>>,
    ds: Vec<f64>,
    dz: Vec<f64>,
    de: Vec<f64>,
    s_trial: Vec<f64>,
    e_trial: Vec<f64>,
}

/// The multiple-shooting interior-point solver for problems with `NX` states and `NU`
/// controls, with its workspace allocated once for horizons up to a capacity.
///
/// `solve` starts from the current [`Iterate`]: set an initial guess with
/// [`Solver::initialize_constant`] or [`Solver::iterate_mut`], or keep the previous solution
/// (shifted with [`Iterate::shift`]) for a warm start.
#[derive(Debug, Clone)]
pub struct Solver<const NX: usize, const NU: usize> {
    settings: SolverSettings,
    capacity: usize,
    num_path: usize,
    iterate: Iterate<NX, NU>,
    stages: Vec<StageWork<NX, NU>>,
    path: PathWork<NX, NU>,
    delta_last: f64,
    /// Filter entries `(constraint violation, barrier objective)`.
    filter: Vec<(f64, f64)>,
    /// `(cost, log-barrier sum, violation)` of the current iterate when known (it was the
    /// accepted trial point), so the next merit evaluation costs nothing.
    merit_cache: Option<(f64, f64, f64)>,
    /// The same quantities of the last trial point.
    last_trial: (f64, f64, f64),
}

/// What [`Solver::directions`] derives from the primal step.
#[derive(Debug, Clone, Copy)]
struct Directions {
    alpha_primal: f64,
    alpha_dual: f64,
    slope: f64,
    step_norm: f64,
}

/// Residual norms and the data the barrier update needs.
#[derive(Debug, Clone, Copy)]
struct Residuals {
    stationarity: f64,
    feasibility: f64,
    complementarity: f64,
    scale_dual: f64,
    scale_comp: f64,
    /// Smallest and largest complementarity product, so that `max |c z - mu|` for any
    /// `mu` is known without another pass.
    product_min: f64,
    product_max: f64,
}

impl Residuals {
    fn complementarity_at(&self, mu: f64) -> f64 {
        if self.product_max < self.product_min {
            0.0
        } else {
            (self.product_max - mu)
                .abs()
                .max((mu - self.product_min).abs())
        }
    }
}

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// A solver for horizons up to `capacity` with `num_path` path constraints per stage.
    pub fn new(
        capacity: usize,
        num_path: usize,
        settings: SolverSettings,
    ) -> Result<Self, SettingsError> {
        settings.validate()?;
        if num_path > MAX_PATH_CONSTRAINTS {
            return Err(SettingsError {
                field: "num_path",
                reason: format!(
                    "at most {MAX_PATH_CONSTRAINTS} path constraints per stage, got {num_path}"
                ),
            });
        }
        if capacity == 0 {
            return Err(SettingsError {
                field: "capacity",
                reason: "the horizon capacity must be at least 1".into(),
            });
        }
        let n = capacity + 1;
        Ok(Self {
            settings,
            capacity,
            num_path,
            iterate: Iterate::new(capacity, num_path),
            stages: vec![StageWork::default(); n],
            path: PathWork {
                g: vec![0.0; n * num_path],
                gx: vec![SVector::zeros(); n * num_path],
                gu: vec![SVector::zeros(); n * num_path],
                ds: vec![0.0; n * num_path],
                dz: vec![0.0; n * num_path],
                s_trial: vec![0.0; n * num_path],
                de: vec![0.0; n * num_path],
                e_trial: vec![0.0; n * num_path],
            },
            delta_last: 0.0,
            filter: Vec::with_capacity(256),
            merit_cache: None,
            last_trial: (0.0, 0.0, 0.0),
        })
    }

    /// The settings in force.
    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }

    /// Replaces the settings (validated).
    pub fn set_settings(&mut self, settings: SolverSettings) -> Result<(), SettingsError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The largest horizon this solver accepts.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The current primal-dual point (the solution after a solve).
    pub fn iterate(&self) -> &Iterate<NX, NU> {
        &self.iterate
    }

    /// Mutable access to the primal-dual point, to set an initial guess or shift it.
    pub fn iterate_mut(&mut self) -> &mut Iterate<NX, NU> {
        &mut self.iterate
    }

    /// A cold start: every state `x` (the fixed first state where the problem has one),
    /// every control `u`, duals and the remembered regularisation forgotten, so that
    /// repeated cold solves of one problem are identical.
    pub fn initialize_constant<P: Ocp<NX, NU>>(&mut self, problem: &P, x: [f64; NX], u: [f64; NU]) {
        let n = problem.horizon().min(self.capacity);
        self.iterate.horizon = n;
        for k in 0..=n {
            self.iterate.x[k] = x.into();
        }
        if let Some(x0) = problem.fixed_initial_state() {
            self.iterate.x[0] = x0.into();
        }
        for k in 0..n {
            self.iterate.u[k] = u.into();
        }
        self.iterate.forget_duals();
        self.delta_last = 0.0;
    }

    /// The objective of `problem` at the current iterate.
    pub fn objective<P: Ocp<NX, NU>>(&self, problem: &P) -> f64 {
        let n = self.iterate.horizon;
        let mut total = 0.0;
        for k in 0..n {
            total += problem.stage_cost(k, &self.iterate.state(k), &self.iterate.control(k));
        }
        total + problem.terminal_cost(&self.iterate.state(n))
    }

    /// Solves `problem` from the current iterate. Never panics: trouble is a status.
    pub fn solve<P: Ocp<NX, NU>>(&mut self, problem: &P) -> SolveInfo {
        let start = Instant::now();
        let mut info = SolveInfo {
            status: SolveStatus::InvalidProblem,
            iterations: 0,
            objective: f64::NAN,
            kkt: KktResiduals::default(),
            mu: 0.0,
            regularization: 0.0,
            factorizations: 0,
            line_search_trials: 0,
            solve_time: Default::default(),
        };
        let status = self.run(problem, &mut info, start);
        info.status = status;
        info.solve_time = start.elapsed();
        info
    }

    fn run<P: Ocp<NX, NU>>(
        &mut self,
        problem: &P,
        info: &mut SolveInfo,
        start: Instant,
    ) -> SolveStatus {
        let n = problem.horizon();
        if n == 0 || n > self.capacity || problem.num_path_constraints() != self.num_path {
            return SolveStatus::InvalidProblem;
        }
        if n != self.iterate.horizon {
            if n > self.iterate.horizon {
                self.iterate.resize(n);
            } else {
                self.iterate.horizon = n;
            }
        }
        let fixed = problem.fixed_initial_state();
        if let Err(status) = self.load_bounds(problem, n, fixed.is_some()) {
            return status;
        }
        if let Some(x0) = fixed {
            if x0.iter().any(|v| !v.is_finite()) {
                return SolveStatus::NonFinite;
            }
            self.iterate.x[0] = x0.into();
            self.iterate.lam[0] = SVector::zeros();
        } else {
            self.iterate.lam[0] = SVector::zeros();
        }
        let it = &self.iterate;
        if it.x[..=n].iter().any(|v| v.iter().any(|e| !e.is_finite()))
            || it.u[..n].iter().any(|v| v.iter().any(|e| !e.is_finite()))
        {
            return SolveStatus::NonFinite;
        }

        let warm = self.iterate.has_duals;
        if !warm {
            // A cold start learns its regularisation afresh.
            self.delta_last = 0.0;
        }
        let settings = self.settings.clone();
        let push = if warm {
            settings.warm_bound_push
        } else {
            settings.bound_push
        };
        self.push_into_interior(n, push);
        let mut mu = if warm {
            settings.warm_mu_init
        } else {
            settings.mu_init
        };
        self.initialize_duals(problem, n, warm, push);

        let free = fixed.is_none();
        // Warm starts sit near a solution, where the exact Hessian is (almost) convex.
        let fallback = settings.cost_hessian_fallback && !warm;
        let mu_min = settings.tolerance / 10.0;
        let mut primal_scale = self.iterate.x[..=n]
            .iter()
            .map(|v| v.amax())
            .chain(self.iterate.u[..n].iter().map(|v| v.amax()))
            .fold(0.0, f64::max);
        let mut filter_theta_max = f64::NAN;
        let mut filter_theta_min = f64::NAN;
        self.filter.clear();
        self.merit_cache = None;
        let mut stalls = 0usize;
        let mut last = Residuals {
            stationarity: f64::NAN,
            feasibility: f64::NAN,
            complementarity: f64::NAN,
            scale_dual: 1.0,
            scale_comp: 1.0,
            product_min: f64::INFINITY,
            product_max: f64::NEG_INFINITY,
        };
        let mut iteration = 0usize;
        let status = loop {
            if !self.evaluate(problem, n, settings.hessian) {
                break SolveStatus::NonFinite;
            }
            let res = self.residuals(n, free);
            last = res;
            let error = (res.stationarity / res.scale_dual)
                .max(res.feasibility)
                .max(res.complementarity / res.scale_comp);
            if !error.is_finite() {
                break SolveStatus::NonFinite;
            }
            if error <= settings.tolerance {
                break SolveStatus::Converged;
            }
            if iteration >= settings.max_iterations {
                break SolveStatus::MaxIterations;
            }
            if let Some(limit) = settings.time_limit {
                if start.elapsed() >= limit {
                    break SolveStatus::TimeLimit;
                }
            }
            // Monotone barrier update: leave a barrier subproblem once it is solved well enough.
            loop {
                let comp_mu = res.complementarity_at(mu);
                let err_mu = (res.stationarity / res.scale_dual)
                    .max(res.feasibility)
                    .max(comp_mu / res.scale_comp);
                if err_mu <= KAPPA_EPSILON * mu && mu > mu_min {
                    mu = mu_min.max((0.2 * mu).min(mu.powf(1.5)));
                    self.filter.clear();
                } else {
                    break;
                }
            }
            let tau = 0.99_f64.max(1.0 - mu);

            self.condense(n, mu, free);
            if fallback && !backward(&mut self.stages, n, 0.0, free) {
                info.factorizations += 1;
                for st in &mut self.stages[..=n] {
                    if let Some((xx, ux, uu)) = st.cost_hessian {
                        (st.hxx, st.hux, st.huu) = (xx, ux, uu);
                    }
                }
                self.condense(n, mu, free);
            }
            let Some(delta) = self.factorize(n, free, &mut info.factorizations) else {
                break SolveStatus::Stalled;
            };
            info.regularization = info.regularization.max(delta);
            forward(&mut self.stages, n, free);
            let dirs = self.directions(n, mu, tau);
            let (alpha_primal_max, alpha_dual) = (dirs.alpha_primal, dirs.alpha_dual);

            // Filter line search (Waechter & Biegler 2006): a trial point is acceptable when it
            // reduces the constraint violation or the barrier objective enough and is not
            // dominated by an earlier iterate.
            let (phi0, theta0) = self.current_merit(n, mu);
            if filter_theta_max.is_nan() {
                filter_theta_max = 1e4 * theta0.max(1.0);
                filter_theta_min = 1e-4 * theta0.max(1.0);
            }
            let slope = dirs.slope;
            let mut alpha = alpha_primal_max;
            let mut accepted = false;
            let mut f_type = false;
            let slack = 10.0 * f64::EPSILON * phi0.abs().max(1.0);
            for _ in 0..MAX_BACKTRACKS {
                info.line_search_trials += 1;
                let (phi, theta) = self.trial_merit(problem, n, alpha, mu);
                let in_filter = theta > filter_theta_max
                    || self.filter.iter().any(|&(tj, pj)| {
                        theta >= (1.0 - GAMMA_THETA) * tj && phi >= pj - GAMMA_PHI * tj
                    });
                if phi.is_finite() && theta.is_finite() && !in_filter {
                    let switching = slope < 0.0
                        && alpha * (-slope).powf(S_PHI) > DELTA_SWITCH * theta0.powf(S_THETA);
                    if theta0 <= filter_theta_min && switching {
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
                let (phi, theta) = self.trial_merit(problem, n, alpha, mu);
                if !phi.is_finite() || !theta.is_finite() {
                    alpha = 0.0;
                }
            }
            let step_norm = dirs.step_norm * alpha;
            let scale = primal_scale.max(1.0);
            if !accepted || step_norm <= 1e-15 * scale {
                stalls += 1;
            } else {
                stalls = 0;
            }
            if settings.verbose {
                eprintln!(
                    "iter {iteration:3}  error {error:9.2e}  stat {:9.2e}  feas {:9.2e}  comp {:9.2e}  mu {mu:8.1e}  reg {delta:8.1e}  alpha {alpha:8.2e} / {alpha_primal_max:8.2e}  dual {alpha_dual:8.2e}  {}",
                    res.stationarity,
                    res.feasibility,
                    res.complementarity,
                    if accepted { if f_type { "f" } else { "h" } } else { "rejected" }
                );
            }
            primal_scale = self.accept(n, alpha, alpha_dual, mu);
            if alpha > 0.0 {
                let (c, log, v) = self.last_trial;
                self.merit_cache =
                    (c.is_finite() && log.is_finite() && v.is_finite()).then_some((c, log, v));
            }
            iteration += 1;
            if stalls >= MAX_STALLS {
                let res = self.residuals(n, free);
                last = res;
                let error = (res.stationarity / res.scale_dual)
                    .max(res.feasibility)
                    .max(res.complementarity / res.scale_comp);
                break if error <= settings.acceptable_tolerance {
                    SolveStatus::Acceptable
                } else if res.feasibility > settings.tolerance {
                    SolveStatus::Infeasible
                } else {
                    SolveStatus::Stalled
                };
            }
        };
        info.iterations = iteration;
        info.mu = mu;
        info.kkt = KktResiduals {
            stationarity: last.stationarity,
            feasibility: last.feasibility,
            complementarity: last.complementarity,
            path_violation: self.iterate.e[..(n + 1) * self.num_path]
                .iter()
                .fold(0.0, |a: f64, &b| a.max(b)),
        };
        info.objective = self.objective(problem);
        self.iterate.has_duals = status != SolveStatus::NonFinite;
        status
    }

    /// Copies the problem's bounds into the workspace and checks them.
    fn load_bounds<P: Ocp<NX, NU>>(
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
    fn push_into_interior(&mut self, n: usize, push: f64) {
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
    fn initialize_duals<P: Ocp<NX, NU>>(&mut self, problem: &P, n: usize, warm: bool, push: f64) {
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

    /// Evaluates values, first derivatives and the Newton Hessian at the current iterate.
    /// Returns `false` when anything is not finite.
    fn evaluate<P: Ocp<NX, NU>>(&mut self, problem: &P, n: usize, mode: HessianMode) -> bool {
        let m = self.num_path;
        let mut ok = true;
        for k in 0..=n {
            let x = self.iterate.state(k);
            let range = k * m..(k + 1) * m;
            let zk = &self.iterate.z[range.clone()];
            let st = &mut self.stages[k];
            if k < n {
                let u = self.iterate.control(k);
                let mut cd = CostDerivatives::default();
                let own_cost = problem.stage_cost_derivatives(k, &x, &u, &mut cd);
                let lam_next: [f64; NX] = match mode {
                    HessianMode::Exact => self.iterate.lam[k + 1].into(),
                    HessianMode::GaussNewton => [0.0; NX],
                };
                let dynamics = if own_cost {
                    problem.dynamics_derivatives(k, &x, &u, &lam_next)
                } else {
                    None
                };
                let mut d = match (mode, dynamics) {
                    (_, Some(dd)) => {
                        let mut h = StageHessian::default();
                        let gn = mode == HessianMode::GaussNewton
                            && problem.gauss_newton_stage(k, &x, &u, &mut h);
                        let (hxx, hux, huu) = if gn {
                            (h.xx, h.ux, h.uu)
                        } else if mode == HessianMode::GaussNewton {
                            (cd.hessian.xx, cd.hessian.ux, cd.hessian.uu)
                        } else {
                            (
                                dd.hxx + cd.hessian.xx,
                                dd.hux + cd.hessian.ux,
                                dd.huu + cd.hessian.uu,
                            )
                        };
                        StageDerivatives {
                            f: dd.f,
                            a: dd.a,
                            b: dd.b,
                            cost: cd.value,
                            gx: cd.grad_x,
                            gu: cd.grad_u,
                            hxx,
                            hux,
                            huu,
                        }
                    }
                    (HessianMode::Exact, None) => {
                        stage_second_order(problem, k, &x, &u, &self.iterate.lam[k + 1], !own_cost)
                    }
                    (HessianMode::GaussNewton, None) => {
                        let mut d = stage_first_order(problem, k, &x, &u, !own_cost);
                        let mut h = StageHessian::default();
                        if problem.gauss_newton_stage(k, &x, &u, &mut h) {
                            d.hxx = h.xx;
                            d.hux = h.ux;
                            d.huu = h.uu;
                        } else if own_cost {
                            d.hxx = cd.hessian.xx;
                            d.hux = cd.hessian.ux;
                            d.huu = cd.hessian.uu;
                        } else {
                            let so = second_order(&StageCost { problem, k }, &x, &u);
                            d.hxx = so.hxx;
                            d.hux = so.hux;
                            d.huu = so.huu;
                        }
                        d
                    }
                };
                if own_cost && dynamics.is_none() {
                    d.cost = cd.value;
                    d.gx = cd.grad_x;
                    d.gu = cd.grad_u;
                    if mode == HessianMode::Exact {
                        d.hxx += cd.hessian.xx;
                        d.hux += cd.hessian.ux;
                        d.huu += cd.hessian.uu;
                    }
                }
                st.f = d.f;
                st.a = d.a;
                st.b = d.b;
                st.c = d.f - self.iterate.x[k + 1];
                st.cost = d.cost;
                st.grad_x = d.gx;
                st.grad_u = d.gu;
                st.hxx = d.hxx;
                st.hux = d.hux;
                st.huu = d.huu;
                st.cost_hessian = own_cost.then_some((cd.hessian.xx, cd.hessian.ux, cd.hessian.uu));
                if m > 0 {
                    constraint_jacobians(
                        problem,
                        k,
                        &x,
                        Some(&u),
                        &mut self.path.g[range.clone()],
                        &mut self.path.gx[range.clone()],
                        &mut self.path.gu[range.clone()],
                    );
                    if mode == HessianMode::Exact {
                        let so = second_order(&ConstraintLagrangian { problem, k, z: zk }, &x, &u);
                        st.hxx += so.hxx;
                        st.hux += so.hux;
                        st.huu += so.huu;
                    }
                }
            } else {
                st.f = SVector::zeros();
                st.c = SVector::zeros();
                let mut no_u = [SVector::<f64, NU>::zeros(); MAX_PATH_CONSTRAINTS];
                constraint_jacobians::<P, NX, NU>(
                    problem,
                    k,
                    &x,
                    None,
                    &mut self.path.g[range.clone()],
                    &mut self.path.gx[range.clone()],
                    &mut no_u[..m],
                );
                self.path.gu[range.clone()]
                    .iter_mut()
                    .for_each(|v| *v = SVector::zeros());
                let mut cd = CostDerivatives::<NX, NU>::default();
                if problem.terminal_cost_derivatives(&x, &mut cd) {
                    st.cost = cd.value;
                    st.grad_x = cd.grad_x;
                    let mut hg = SMatrix::<f64, NX, NX>::zeros();
                    st.hxx = if mode == HessianMode::GaussNewton
                        && problem.gauss_newton_terminal(&x, &mut hg)
                    {
                        hg
                    } else {
                        cd.hessian.xx
                    };
                    if mode == HessianMode::Exact && m > 0 {
                        let lag = TerminalLagrangian::<P, NU> {
                            problem,
                            k,
                            cost_weight: 0.0,
                            z: zk,
                        };
                        st.hxx += second_order_x(&lag, &x).2;
                    }
                } else {
                    match mode {
                        HessianMode::Exact => {
                            let lag = TerminalLagrangian::<P, NU> {
                                problem,
                                k,
                                cost_weight: 1.0,
                                z: zk,
                            };
                            let (mut value, mut gx, h) = second_order_x(&lag, &x);
                            for i in 0..m {
                                gx -= self.path.gx[k * m + i] * zk[i];
                                value -= self.path.g[k * m + i] * zk[i];
                            }
                            st.cost = value;
                            st.grad_x = gx;
                            st.hxx = h;
                        }
                        HessianMode::GaussNewton => {
                            let cost = TerminalCost::<P, NU> { problem };
                            let (value, gx, h) = second_order_x(&cost, &x);
                            st.cost = value;
                            st.grad_x = gx;
                            let mut hg = SMatrix::<f64, NX, NX>::zeros();
                            st.hxx = if problem.gauss_newton_terminal(&x, &mut hg) {
                                hg
                            } else {
                                h
                            };
                        }
                    }
                }
                st.grad_u = SVector::zeros();
                st.hux = SMatrix::zeros();
                st.huu = SMatrix::zeros();
                st.cost_hessian = (m == 0).then_some((st.hxx, st.hux, st.huu));
            }
            ok &= st.cost.is_finite()
                && st.f.iter().all(|v| v.is_finite())
                && st.a.iter().all(|v| v.is_finite())
                && st.b.iter().all(|v| v.is_finite())
                && st.grad_x.iter().all(|v| v.is_finite())
                && st.grad_u.iter().all(|v| v.is_finite())
                && st.hxx.iter().all(|v| v.is_finite())
                && st.hux.iter().all(|v| v.is_finite())
                && st.huu.iter().all(|v| v.is_finite());
        }
        let range = 0..(n + 1) * m;
        ok && self.path.g[range.clone()].iter().all(|v| v.is_finite())
            && self.path.gx[range.clone()]
                .iter()
                .all(|v| v.iter().all(|e| e.is_finite()))
            && self.path.gu[range]
                .iter()
                .all(|v| v.iter().all(|e| e.is_finite()))
    }

    /// Infinity norms of the KKT residuals for barrier parameter `mu`, with IPOPT's scaling.
    fn residuals(&self, n: usize, free: bool) -> Residuals {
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
    fn condense(&mut self, n: usize, mu: f64, _free: bool) {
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
    fn factorize(&mut self, n: usize, free: bool, count: &mut usize) -> Option<f64> {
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
    fn directions(&mut self, n: usize, mu: f64, tau: f64) -> Directions {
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

    /// The sum of `ln(distance to bounds)` (and of `ln s`) at a primal point: the barrier
    /// term is `-mu` times it.
    fn log_barrier(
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
            let xk = x(k);
            for i in 0..NX {
                if st.lo_x[i].is_finite() {
                    log.push(xk[i] - st.lo_x[i]);
                }
                if st.hi_x[i].is_finite() {
                    log.push(st.hi_x[i] - xk[i]);
                }
            }
            if k < n {
                let uk = u(k);
                for i in 0..NU {
                    if st.lo_u[i].is_finite() {
                        log.push(uk[i] - st.lo_u[i]);
                    }
                    if st.hi_u[i].is_finite() {
                        log.push(st.hi_u[i] - uk[i]);
                    }
                }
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
    fn current_merit(&self, n: usize, mu: f64) -> (f64, f64) {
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
        if let Some((c, log, v)) = self.merit_cache {
            return (c - mu * log, v);
        }
        let it = &self.iterate;
        let log = self.log_barrier(n, |k| it.x[k], |k| it.u[k], &it.s, &it.e);
        (cost - mu * log, viol)
    }

    /// Sets the trial point at step `alpha` and returns its barrier objective and l1
    /// constraint violation (infinite when not finite).
    fn trial_merit<P: Ocp<NX, NU>>(
        &mut self,
        problem: &P,
        n: usize,
        alpha: f64,
        mu: f64,
    ) -> (f64, f64) {
        let m = self.num_path;
        for k in 0..=n {
            let st = &mut self.stages[k];
            st.x_trial = self.iterate.x[k] + st.dx * alpha;
            if k < n {
                st.u_trial = self.iterate.u[k] + st.du * alpha;
            }
        }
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
        let stages = &self.stages;
        let log = self.log_barrier(
            n,
            |k| stages[k].x_trial,
            |k| stages[k].u_trial,
            &self.path.s_trial,
            &self.path.e_trial,
        );
        self.last_trial = (cost, log, viol);
        let phi = cost - mu * log;
        if phi.is_nan() || viol.is_nan() {
            (f64::INFINITY, f64::INFINITY)
        } else {
            (phi, viol)
        }
    }

    /// Moves to the trial point (primal step `alpha`, costates likewise, bound and path
    /// multipliers with `alpha_dual`) and keeps multipliers near their barrier values.
    fn accept(&mut self, n: usize, alpha: f64, alpha_dual: f64, mu: f64) -> f64 {
        let mut primal_norm = 0.0_f64;
        let m = self.num_path;
        let it = &mut self.iterate;
        let clamp =
            |z: f64, d: f64| -> f64 { z.min(KAPPA_SIGMA * mu / d).max(mu / (KAPPA_SIGMA * d)) };
        for k in 0..=n {
            let st = &self.stages[k];
            it.x[k] += st.dx * alpha;
            primal_norm = primal_norm.max(it.x[k].amax());
            let lam = it.lam[k];
            it.lam[k] = lam + (st.lam_new - lam) * alpha;
            for i in 0..NX {
                if st.lo_x[i].is_finite() {
                    let z = it.zl_x[k][i] + alpha_dual * st.dzl_x[i];
                    it.zl_x[k][i] = clamp(z, it.x[k][i] - st.lo_x[i]);
                }
                if st.hi_x[i].is_finite() {
                    let z = it.zu_x[k][i] + alpha_dual * st.dzu_x[i];
                    it.zu_x[k][i] = clamp(z, st.hi_x[i] - it.x[k][i]);
                }
            }
            if k < n {
                it.u[k] += st.du * alpha;
                primal_norm = primal_norm.max(it.u[k].amax());
                for i in 0..NU {
                    if st.lo_u[i].is_finite() {
                        let z = it.zl_u[k][i] + alpha_dual * st.dzl_u[i];
                        it.zl_u[k][i] = clamp(z, it.u[k][i] - st.lo_u[i]);
                    }
                    if st.hi_u[i].is_finite() {
                        let z = it.zu_u[k][i] + alpha_dual * st.dzu_u[i];
                        it.zu_u[k][i] = clamp(z, st.hi_u[i] - it.u[k][i]);
                    }
                }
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
}
