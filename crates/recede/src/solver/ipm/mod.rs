//! The interior-point iteration: evaluation, KKT residuals, barrier update, Newton step by
//! Riccati recursion, fraction-to-the-boundary rule and merit line search.
//!
//! The phases live in the submodules: `start` (bounds, interior push, initial duals),
//! `evaluate` (values and derivatives), `kkt` (residuals, barrier condensing,
//! factorisation, dual steps) and `merit` (barrier objective, trial points, accepted
//! step); `realtime` splits one Newton step into preparation, feedback and finish (the
//! real-time iteration); this file holds the workspace and the main loop.

mod adaptive;
mod bounds;
mod evaluate;
mod kkt;
mod merit;
mod observer;
mod realtime;
mod start;
mod work;

use super::derivatives::{
    constraint_jacobians, second_order, second_order_x, stage_first_order, stage_second_order,
    ConstraintLagrangian, StageCost, TerminalCost, TerminalLagrangian,
};
use super::riccati::{backward, backward_vector, forward, StageWork};
use super::{
    BarrierStrategy, HessianMode, Iterate, KktResiduals, SettingsError, SolveInfo, SolveStatus,
    SolverSettings,
};
use crate::ocp::{CostDerivatives, Ocp, StageHessian, MAX_PATH_CONSTRAINTS};
use adaptive::Adaptive;
use nalgebra::{SMatrix, SVector};
use observer::IterationRecord;
pub use realtime::RealTimeStep;
use start::Begin;
use std::time::Instant;
use work::{
    elastic_terms, Directions, FilterLimits, LineStep, LogSum, MeritParts, PathWork, Point,
    Residuals,
};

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
/// Relative round-off of the barrier objective, in units of machine epsilon times its
/// magnitude: below it the line search cannot tell a decrease from noise. At the barrier
/// floor of the presets' MHE the trial points' merit scatters by up to about 70 of them.
const ROUNDOFF: f64 = 100.0;
/// Backtracking steps before the line search gives up.
const MAX_BACKTRACKS: usize = 40;
/// Consecutive unproductive iterations before the solver reports that it is stuck.
const MAX_STALLS: usize = 4;
/// Scaling threshold of IPOPT's scaled optimality error.
const S_MAX: f64 = 100.0;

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
    /// The merit parts of the current iterate when known (it was the accepted trial
    /// point), so the next merit evaluation costs nothing.
    merit_cache: Option<MeritParts>,
    /// The same quantities of the last trial point.
    last_trial: MeritParts,
    /// Whether the next line search evaluates its first trial point's derivatives too.
    speculate: bool,
    /// Whether the last trial point's derivatives are in the workspace, and finite.
    trial_eval: Option<bool>,
    /// The same for the current iterate: set when the accepted trial point was evaluated
    /// with its derivatives, so the next iteration need not evaluate it again.
    evaluated: Option<bool>,
    /// The factorised Newton step of [`Solver::prepare_realtime`] that the feedback and
    /// finish of the real-time iteration use; forgotten by anything that overwrites the
    /// workspace.
    realtime: Option<realtime::Prepared<NX, NU>>,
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
            last_trial: MeritParts::default(),
            speculate: true,
            trial_eval: None,
            evaluated: None,
            realtime: None,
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
        self.realtime = None;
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
        self.realtime = None;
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

    /// The interior-point loop: evaluate, test convergence, update the barrier, take a
    /// Newton step, search along it, accept.
    fn run<P: Ocp<NX, NU>>(
        &mut self,
        problem: &P,
        info: &mut SolveInfo,
        start: Instant,
    ) -> SolveStatus {
        let begin = match self.prepare(problem) {
            Ok(begin) => begin,
            Err(status) => return status,
        };
        let Begin { n, free, warm, .. } = begin;
        let settings = self.settings.clone();
        // Warm starts sit near a solution, where the exact Hessian is (almost) convex.
        let fallback = settings.cost_hessian_fallback && !warm;
        let mu_min = settings.tolerance / 10.0;
        let mut mu = begin.mu;
        let strategy = if warm {
            settings.warm_barrier
        } else {
            settings.barrier
        };
        let mut adaptive = (strategy == BarrierStrategy::Adaptive).then(Adaptive::new);
        let mut primal_scale = self.primal_norm(n);
        let mut limits = FilterLimits {
            theta_max: f64::NAN,
            theta_min: f64::NAN,
        };
        let mut stalls = 0usize;
        let mut last = Residuals::UNKNOWN;
        let mut iteration = 0usize;
        let status = loop {
            let finite = match self.evaluated.take() {
                Some(finite) => finite,
                None => self.evaluate(problem, n, settings.hessian, Point::Current),
            };
            if !finite {
                break SolveStatus::NonFinite;
            }
            let res = self.residuals(n, free);
            last = res;
            let error = res.error();
            if let Some(status) = finished(&settings, error, iteration, start) {
                break status;
            }
            let step = match adaptive.as_mut() {
                Some(state) => self.adaptive_step(state, &res, mu, mu_min, n, free, fallback, info),
                None => {
                    mu = self.update_barrier(&res, mu, mu_min);
                    self.newton_step(n, mu, free, fallback, info)
                        .map(|delta| (mu, delta))
                }
            };
            let Some((next, delta)) = step else {
                break SolveStatus::Stalled;
            };
            mu = next;
            let tau = 0.99_f64.max(1.0 - mu);
            let dirs = self.directions(n, mu, tau);
            let step = self.line_search(problem, n, mu, &dirs, &mut limits, info);
            let tiny = dirs.step_norm * step.alpha <= 1e-15 * primal_scale.max(1.0);
            stalls = if !step.accepted || tiny {
                stalls + 1
            } else {
                0
            };
            if settings.verbose {
                observer::log_iteration(&IterationRecord {
                    iteration,
                    error,
                    residuals: &res,
                    mu,
                    regularization: delta,
                    directions: &dirs,
                    step: &step,
                });
            }
            primal_scale = self.accept(n, step.alpha, dirs.alpha_dual, mu);
            if step.alpha > 0.0 {
                self.merit_cache = self.last_trial.is_finite().then_some(self.last_trial);
            }
            iteration += 1;
            if stalls >= MAX_STALLS {
                // The residuals of the iterate returned, at its own derivatives.
                let finite = match self.evaluated.take() {
                    Some(finite) => finite,
                    None => self.evaluate(problem, n, settings.hessian, Point::Current),
                };
                if finite {
                    last = self.residuals(n, free);
                }
                break stuck_status(&settings, &last);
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

    /// Monotone barrier update: leaves each barrier subproblem that is solved well enough
    /// (and forgets the filter with it).
    fn update_barrier(&mut self, res: &Residuals, mut mu: f64, mu_min: f64) -> f64 {
        while res.error_at(mu) <= KAPPA_EPSILON * mu && mu > mu_min {
            mu = mu_min.max((0.2 * mu).min(mu.powf(1.5)));
            self.filter.clear();
        }
        mu
    }

    /// Condenses and factorises the Newton system (first with the cost's own Hessian when
    /// `fallback` and the exact one is not convex), then rolls the step out. Returns the
    /// regularisation, or `None` when no regularisation gives the right inertia.
    fn newton_step(
        &mut self,
        n: usize,
        mu: f64,
        free: bool,
        fallback: bool,
        info: &mut SolveInfo,
    ) -> Option<f64> {
        let delta = self.condense_factorize(n, mu, free, fallback, &mut info.factorizations)?;
        info.regularization = info.regularization.max(delta);
        forward(&mut self.stages, n, free);
        Some(delta)
    }

    /// The backward half of [`Solver::newton_step`]: condensing and the inertia-correcting
    /// factorisation, counted in `count`.
    fn condense_factorize(
        &mut self,
        n: usize,
        mu: f64,
        free: bool,
        fallback: bool,
        count: &mut usize,
    ) -> Option<f64> {
        self.condense(n, mu, free);
        if fallback && !backward(&mut self.stages, n, 0.0, free) {
            *count += 1;
            for st in &mut self.stages[..=n] {
                if st.has_cost_hessian {
                    let h = st.cost_hessian;
                    (st.hxx, st.hux, st.huu) = (h.xx, h.ux, h.uu);
                }
            }
            self.condense(n, mu, free);
        }
        self.factorize(n, free, count)
    }

    /// The largest primal magnitude of the current iterate.
    fn primal_norm(&self, n: usize) -> f64 {
        self.iterate.x[..=n]
            .iter()
            .map(|v| v.amax())
            .chain(self.iterate.u[..n].iter().map(|v| v.amax()))
            .fold(0.0, f64::max)
    }
}

/// The status when the loop ends before a step: a non-finite error, convergence, or a
/// budget (iterations, time) spent.
fn finished(
    settings: &SolverSettings,
    error: f64,
    iteration: usize,
    start: Instant,
) -> Option<SolveStatus> {
    if !error.is_finite() {
        Some(SolveStatus::NonFinite)
    } else if error <= settings.tolerance {
        Some(SolveStatus::Converged)
    } else if iteration >= settings.max_iterations {
        Some(SolveStatus::MaxIterations)
    } else if settings
        .time_limit
        .is_some_and(|limit| start.elapsed() >= limit)
    {
        Some(SolveStatus::TimeLimit)
    } else {
        None
    }
}

/// The status when progress has stopped: acceptable, infeasible or stalled.
fn stuck_status(settings: &SolverSettings, res: &Residuals) -> SolveStatus {
    if res.error() <= settings.acceptable_tolerance {
        SolveStatus::Acceptable
    } else if res.feasibility > settings.tolerance {
        SolveStatus::Infeasible
    } else {
        SolveStatus::Stalled
    }
}
