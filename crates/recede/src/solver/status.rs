use std::fmt;
use std::time::Duration;

/// How a solve ended. Non-convergence is a status, never a panic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SolveStatus {
    /// The scaled KKT error is below the tolerance.
    Converged,
    /// The iterates stopped making progress at the limit of floating-point precision with
    /// the scaled KKT error below the acceptable tolerance (IPOPT's "solved to acceptable
    /// level"): usable, but not to the requested tolerance.
    Acceptable,
    /// The iteration limit was reached first.
    MaxIterations,
    /// The time budget ran out first.
    TimeLimit,
    /// The iterates stopped making progress while the constraints are still violated: the
    /// problem is (locally) infeasible, e.g. a fixed first state outside the state bounds.
    Infeasible,
    /// The iterates stopped making progress on a feasible point (line search failure or no
    /// positive-definite regularisation found).
    Stalled,
    /// A function value or derivative was NaN or infinite, or the data was not finite.
    NonFinite,
    /// The problem does not fit the solver: horizon above capacity, wrong number of path
    /// constraints, or a lower bound above its upper bound.
    InvalidProblem,
}

impl SolveStatus {
    /// Whether the result met the requested tolerance.
    pub fn is_converged(self) -> bool {
        self == SolveStatus::Converged
    }

    /// Whether the result can be used as an optimum: converged, or acceptable.
    pub fn is_usable(self) -> bool {
        matches!(self, SolveStatus::Converged | SolveStatus::Acceptable)
    }

    /// A short snake-case name, as written to CSV and JSON files.
    pub fn as_str(self) -> &'static str {
        match self {
            SolveStatus::Converged => "converged",
            SolveStatus::Acceptable => "acceptable",
            SolveStatus::MaxIterations => "max_iterations",
            SolveStatus::TimeLimit => "time_limit",
            SolveStatus::Infeasible => "infeasible",
            SolveStatus::Stalled => "stalled",
            SolveStatus::NonFinite => "non_finite",
            SolveStatus::InvalidProblem => "invalid_problem",
        }
    }
}

impl fmt::Display for SolveStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Unscaled infinity norms of the KKT conditions at the returned point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KktResiduals {
    /// Gradient of the Lagrangian with respect to states and controls.
    pub stationarity: f64,
    /// Dynamics defects and path-constraint violation.
    pub feasibility: f64,
    /// Complementarity of bounds and path constraints with their multipliers.
    pub complementarity: f64,
    /// The largest elastic slack: how far (in the constraint function's units) the returned
    /// point violates a path constraint; zero when every path constraint holds.
    pub path_violation: f64,
}

/// The outcome of one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveInfo {
    /// How the solve ended.
    pub status: SolveStatus,
    /// Interior-point iterations taken.
    pub iterations: usize,
    /// Objective value at the returned point.
    pub objective: f64,
    /// KKT residuals at the returned point.
    pub kkt: KktResiduals,
    /// Final barrier parameter.
    pub mu: f64,
    /// Largest Hessian regularisation used in this solve.
    pub regularization: f64,
    /// Riccati factorisations (more than one per iteration when the Hessian needed
    /// regularising).
    pub factorizations: usize,
    /// Trial points evaluated by the line search.
    pub line_search_trials: usize,
    /// Wall-clock time of the solve.
    pub solve_time: Duration,
}
