//! The small typed values the phases hand each other: residual norms, step directions,
//! line-search outcome, filter envelope, merit parts, path-constraint workspace.

use nalgebra::SVector;

/// A sum of logarithms computed as the logarithm of running products: the barrier has
/// hundreds of terms and `ln` dominates its cost otherwise.
#[derive(Default)]
pub(super) struct LogSum {
    product: Option<f64>,
    sum: f64,
}

impl LogSum {
    #[inline]
    pub(super) fn push(&mut self, value: f64) {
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

    pub(super) fn total(&self) -> f64 {
        self.sum + self.product.map_or(0.0, f64::ln)
    }
}

/// The condensing terms of one (elastic) path constraint `g + s - e = 0` with
/// multiplier `z`, `s z = mu`, `e (rho - z) = mu`: the weight `Sigma = 1 / (s/z + e/(rho-z))`
/// and the corrected residual `g + mu/z - mu/(rho - z)`, so that the multiplier step is
/// `dz = Sigma (G dw + corrected)`. With `rho` infinite (hard) they reduce to `z/s` and
/// `g + mu/z`.
#[inline]
pub(super) fn elastic_terms(g: f64, s: f64, e: f64, z: f64, rho: f64, mu: f64) -> (f64, f64) {
    if rho.is_finite() {
        let rz = rho - z;
        (1.0 / (s / z + e / rz), g + mu / z - mu / rz)
    } else {
        (z / s, g + mu / z)
    }
}

/// Path-constraint data for all stages, `num_path` entries per stage.
#[derive(Debug, Clone)]
pub(super) struct PathWork<const NX: usize, const NU: usize> {
    pub(super) g: Vec<f64>,
    pub(super) gx: Vec<SVector<f64, NX>>,
    pub(super) gu: Vec<SVector<f64, NU>>,
    pub(super) ds: Vec<f64>,
    pub(super) dz: Vec<f64>,
    pub(super) de: Vec<f64>,
    pub(super) s_trial: Vec<f64>,
    pub(super) e_trial: Vec<f64>,
}

/// What [`Solver::directions`] derives from the primal step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Directions {
    pub(super) alpha_primal: f64,
    pub(super) alpha_dual: f64,
    pub(super) slope: f64,
    pub(super) step_norm: f64,
}

/// The filter's envelope: trial points above `theta_max` are rejected, and below
/// `theta_min` the switching condition asks for an Armijo decrease (set at the first
/// iteration from its constraint violation).
#[derive(Debug, Clone, Copy)]
pub(super) struct FilterLimits {
    pub(super) theta_max: f64,
    pub(super) theta_min: f64,
}

/// The outcome of the line search.
#[derive(Debug, Clone, Copy)]
pub(super) struct LineStep {
    /// The primal step taken (0 when even the last trial was not finite).
    pub(super) alpha: f64,
    /// Whether a trial point was acceptable.
    pub(super) accepted: bool,
    /// Whether it was accepted by the Armijo (f-type) rule, so the filter is left alone.
    pub(super) f_type: bool,
}

/// Residual norms and the data the barrier update needs.
#[derive(Debug, Clone, Copy)]
pub(super) struct Residuals {
    pub(super) stationarity: f64,
    pub(super) feasibility: f64,
    pub(super) complementarity: f64,
    pub(super) scale_dual: f64,
    pub(super) scale_comp: f64,
    /// Smallest and largest complementarity product, so that `max |c z - mu|` for any
    /// `mu` is known without another pass.
    pub(super) product_min: f64,
    pub(super) product_max: f64,
}

impl Residuals {
    /// Residuals before the first evaluation.
    pub(super) const UNKNOWN: Residuals = Residuals {
        stationarity: f64::NAN,
        feasibility: f64::NAN,
        complementarity: f64::NAN,
        scale_dual: 1.0,
        scale_comp: 1.0,
        product_min: f64::INFINITY,
        product_max: f64::NEG_INFINITY,
    };

    /// IPOPT's scaled optimality error.
    pub(super) fn error(&self) -> f64 {
        (self.stationarity / self.scale_dual)
            .max(self.feasibility)
            .max(self.complementarity / self.scale_comp)
    }

    /// The scaled error of the barrier subproblem for `mu`.
    pub(super) fn error_at(&self, mu: f64) -> f64 {
        (self.stationarity / self.scale_dual)
            .max(self.feasibility)
            .max(self.complementarity_at(mu) / self.scale_comp)
    }

    /// Largest `|c z - mu|` over the complementarity products `c z`.
    pub(super) fn complementarity_at(&self, mu: f64) -> f64 {
        if self.product_max < self.product_min {
            0.0
        } else {
            (self.product_max - mu)
                .abs()
                .max((mu - self.product_min).abs())
        }
    }
}

/// The parts of the merit function at a primal point: the barrier objective is
/// `cost - mu log_sum`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct MeritParts {
    /// Objective plus the elastic penalty.
    pub(super) cost: f64,
    /// Sum of the logarithms of the distances to the bounds and of the slacks.
    pub(super) log_sum: f64,
    /// l1 norm of the constraint violation.
    pub(super) violation: f64,
}

impl MeritParts {
    /// Whether every part is finite (so the point may be cached).
    pub(super) fn is_finite(&self) -> bool {
        self.cost.is_finite() && self.log_sum.is_finite() && self.violation.is_finite()
    }
}

/// Where [`Solver::evaluate`] evaluates: the current iterate, or the trial point at a
/// primal step (the costates moved by the same step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Point {
    Current,
    Trial(f64),
}
