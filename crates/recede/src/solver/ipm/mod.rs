//! The interior-point iteration: evaluation, KKT residuals, barrier update, Newton step by
//! Riccati recursion, fraction-to-the-boundary rule and merit line search.
//!
//! The phases live in the submodules: `start` (bounds, interior push, initial duals),
//! `evaluate` (values and derivatives), `kkt` (residuals, barrier condensing,
//! factorisation, dual steps) and `merit` (barrier objective, trial points, accepted
//! step); this file holds the workspace and the main loop.

mod evaluate;
mod kkt;
mod merit;
mod start;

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

/// The filter's envelope: trial points above `theta_max` are rejected, and below
/// `theta_min` the switching condition asks for an Armijo decrease (set at the first
/// iteration from its constraint violation).
#[derive(Debug, Clone, Copy)]
struct FilterLimits {
    theta_max: f64,
    theta_min: f64,
}

/// The outcome of the line search.
#[derive(Debug, Clone, Copy)]
struct LineStep {
    /// The primal step taken (0 when even the last trial was not finite).
    alpha: f64,
    /// Whether a trial point was acceptable.
    accepted: bool,
    /// Whether it was accepted by the Armijo (f-type) rule, so the filter is left alone.
    f_type: bool,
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
        let mut limits = FilterLimits {
            theta_max: f64::NAN,
            theta_min: f64::NAN,
        };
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

            let step = self.line_search(problem, n, mu, &dirs, &mut limits, info);
            let (alpha, accepted, f_type) = (step.alpha, step.accepted, step.f_type);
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
}
