//! The verbose log: one line per iteration, built from a record of what the iteration
//! saw and did.

use super::work::{Directions, LineStep, Residuals};

/// What one iteration saw (residuals, barrier parameter) and did (regularisation, step).
pub(super) struct IterationRecord<'a> {
    pub iteration: usize,
    /// The scaled optimality error at the start of the iteration.
    pub error: f64,
    pub residuals: &'a Residuals,
    pub mu: f64,
    pub regularization: f64,
    pub directions: &'a Directions,
    pub step: &'a LineStep,
}

impl std::fmt::Display for IterationRecord<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self.residuals;
        let kind = match (self.step.accepted, self.step.f_type) {
            (false, _) => "rejected",
            (true, true) => "f",
            (true, false) => "h",
        };
        write!(
            f,
            "iter {:3}  error {:9.2e}  stat {:9.2e}  feas {:9.2e}  comp {:9.2e}  mu {:8.1e}  \
             reg {:8.1e}  alpha {:8.2e} / {:8.2e}  dual {:8.2e}  {kind}",
            self.iteration,
            self.error,
            r.stationarity,
            r.feasibility,
            r.complementarity,
            self.mu,
            self.regularization,
            self.step.alpha,
            self.directions.alpha_primal,
            self.directions.alpha_dual,
        )
    }
}

/// Prints the record to standard error (the `verbose` setting).
pub(super) fn log_iteration(record: &IterationRecord<'_>) {
    eprintln!("{record}");
}
