use std::time::Duration;

/// Which Hessian the Newton step uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HessianMode {
    /// The exact Hessian of the Lagrangian (cost, dynamics and constraint curvature), from
    /// second-order dual numbers, regularised when it is not positive definite on the null
    /// space of the linearised dynamics.
    #[default]
    Exact,
    /// Gauss-Newton: the problem's least-squares Hessian of the cost
    /// ([`crate::ocp::Ocp::gauss_newton_stage`]), with the curvature of the dynamics and of
    /// the path constraints dropped. Positive semidefinite by construction, cheaper per
    /// iteration, but only linearly convergent, and the slower the smaller the kept Hessian
    /// is against the dropped curvature. The pendulum swing-up converges with it in 29
    /// iterations (23 exact). A cold seed MPC, with its small control weight 0.05, reaches
    /// the optimum's objective but not the tolerance in 200 iterations (17 exact), and with
    /// a weight of 50 takes 55 (7 exact). The presets' MHE takes more iterations with it
    /// than with the exact Hessian, not fewer.
    GaussNewton,
}

/// How the barrier parameter `mu` moves between iterations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BarrierStrategy {
    /// Fiacco-McCormick: `mu` stays until its barrier subproblem is solved (to 10 `mu`),
    /// then drops to `max(mu_min, min(0.2 mu, mu^1.5))`.
    #[default]
    Monotone,
    /// Mehrotra's probing rule (IPOPT's `mu_strategy adaptive`, `mu_oracle probing`): each
    /// iteration first solves the Newton system for `mu = 0` (the affine step), and takes
    /// `mu = sigma * average complementarity` with `sigma = (affine complementarity /
    /// average)^3`; the step for that `mu` reuses the factorisation. While the KKT error
    /// does not fall by a margin against the worst of its last four values, the solver
    /// switches to the monotone rule from `0.8 *` the average complementarity until that
    /// barrier subproblem is solved. `mu` never rises above its starting value.
    Adaptive,
}

/// Solver settings. Build with [`SolverSettings::default`] and adjust fields; the solver
/// validates them in [`crate::solver::Solver::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct SolverSettings {
    /// Tolerance on the scaled KKT error (stationarity, constraint violation,
    /// complementarity). Default `1e-8`.
    pub tolerance: f64,
    /// When progress stops at the floating-point floor (tiny or rejected steps), a scaled
    /// KKT error below this still counts as a usable, "acceptable" solution. Default `1e-6`.
    pub acceptable_tolerance: f64,
    /// Maximum interior-point iterations per solve. Default `200`.
    pub max_iterations: usize,
    /// Optional wall-clock budget per solve. Default `None`.
    pub time_limit: Option<Duration>,
    /// Hessian choice. Default [`HessianMode::Exact`].
    pub hessian: HessianMode,
    /// Initial barrier parameter of a cold start. Default `0.1`.
    pub mu_init: f64,
    /// Initial barrier parameter of a warm start. Default `1e-6`: a shifted solution is
    /// close to the next optimum, and starting the barrier low saves about a third of the
    /// iterations in the seed closed loop (MPC 7.9 -> 5.6, MHE 11.4 -> 6.1 on average).
    pub warm_mu_init: f64,
    /// The fixed barrier parameter of the real-time iteration
    /// ([`crate::solver::Solver::prepare_realtime`]), which takes one Newton step per
    /// sample and so never drives it down. Default `1e-2`: a small one makes the fraction
    /// to the boundary cut the steps near active bounds and constraints, and the plan lags.
    /// Closed-loop costs against the converged loop's at 1e-6, 1e-3, 1e-2: the seed MPC
    /// +0.71 %, +0.02 %, +0.05 %; the seed MPC around an obstacle +34 %, +1.7 %, +0.4 %
    /// (median primal steps 0.003, 0.3, 1); the pendulum swing-up +9e-8, +4e-6, +4e-5.
    pub realtime_mu: f64,
    /// Relative distance by which a cold start moves variables off their bounds
    /// (IPOPT's `bound_push`). Default `1e-2`.
    pub bound_push: f64,
    /// The same for a warm start. Default `1e-5`.
    pub warm_bound_push: f64,
    /// Smallest bound multiplier a warm start keeps. Default `1e-5`.
    pub warm_multiplier_floor: f64,
    /// Penalty `rho` of the elastic path constraints: each `g(x, u) <= 0` becomes
    /// `g <= e`, `e >= 0`, with `rho * e` added to the cost. An exact penalty: when the
    /// constrained problem is feasible and its multipliers are below `rho`, the solution is
    /// the same, and when noise has pushed the first state where the constraints cannot
    /// all hold, the solver still returns the least-violating plan instead of failing.
    /// `f64::INFINITY` makes the constraints hard. Default `1e4`.
    pub path_penalty: f64,
    /// Print one line per iteration to standard error (residuals, barrier parameter,
    /// regularisation, step sizes). Default `false`.
    pub verbose: bool,
    /// In a cold solve, where the exact Hessian is not positive definite on the null space
    /// of the linearised dynamics, first try the cost's own Hessian alone (the curvature
    /// of the dynamics and constraints dropped: a Gauss-Newton-like step) and regularise
    /// only when that fails too; stages whose problem does not supply
    /// [`crate::ocp::Ocp::stage_cost_derivatives`] keep their exact Hessian. Far from the
    /// solution the regularised exact Hessian takes short steps: a cold seed MPC with
    /// N = 300 takes 29 iterations with the fallback and 80 without, the pendulum
    /// swing-up 23 and 26. Warm starts keep the regularised exact Hessian. Default `true`.
    pub cost_hessian_fallback: bool,
    /// Barrier update of a cold start. Default [`BarrierStrategy::Monotone`].
    pub barrier: BarrierStrategy,
    /// Barrier update of a warm start. Default [`BarrierStrategy::Monotone`]:
    /// [`BarrierStrategy::Adaptive`] cuts the mean warm MPC iterations of the built-in seed,
    /// `dynamic`, `car` and `landmarks` loops by 0.1-0.5 and the MHE ones by 0.3-1.0, but
    /// its second (affine) solve per iteration costs more than those iterations save: the
    /// seed run takes 23 % more instructions with it.
    pub warm_barrier: BarrierStrategy,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-8,
            acceptable_tolerance: 1e-6,
            max_iterations: 200,
            time_limit: None,
            hessian: HessianMode::Exact,
            mu_init: 0.1,
            warm_mu_init: 1e-6,
            realtime_mu: 1e-2,
            bound_push: 1e-2,
            warm_bound_push: 1e-5,
            warm_multiplier_floor: 1e-5,
            path_penalty: 1e4,
            verbose: false,
            cost_hessian_fallback: true,
            barrier: BarrierStrategy::Monotone,
            warm_barrier: BarrierStrategy::Monotone,
        }
    }
}

/// A setting out of its valid range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("solver setting `{field}`: {reason}")]
pub struct SettingsError {
    /// The offending field.
    pub field: &'static str,
    /// Why it is invalid.
    pub reason: String,
}

impl SolverSettings {
    /// Checks every field; the first invalid one is reported.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SettingsError {
                    field,
                    reason: format!("must be a positive finite number, got {v}"),
                })
            }
        };
        positive("tolerance", self.tolerance)?;
        positive("acceptable_tolerance", self.acceptable_tolerance)?;
        if self.acceptable_tolerance < self.tolerance {
            return Err(SettingsError {
                field: "acceptable_tolerance",
                reason: format!(
                    "must not be below tolerance ({}), got {}",
                    self.tolerance, self.acceptable_tolerance
                ),
            });
        }
        positive("mu_init", self.mu_init)?;
        positive("warm_mu_init", self.warm_mu_init)?;
        positive("realtime_mu", self.realtime_mu)?;
        positive("bound_push", self.bound_push)?;
        positive("warm_bound_push", self.warm_bound_push)?;
        positive("warm_multiplier_floor", self.warm_multiplier_floor)?;
        if self.path_penalty.is_nan() || self.path_penalty <= 0.0 {
            return Err(SettingsError {
                field: "path_penalty",
                reason: format!(
                    "must be positive (or infinite for hard constraints), got {}",
                    self.path_penalty
                ),
            });
        }
        if self.bound_push >= 0.5 || self.warm_bound_push >= 0.5 {
            return Err(SettingsError {
                field: "bound_push",
                reason: "must be below 0.5".into(),
            });
        }
        if self.max_iterations == 0 {
            return Err(SettingsError {
                field: "max_iterations",
                reason: "must be at least 1".into(),
            });
        }
        if self.time_limit == Some(Duration::ZERO) {
            return Err(SettingsError {
                field: "time_limit",
                reason: "must be positive when given".into(),
            });
        }
        Ok(())
    }
}
