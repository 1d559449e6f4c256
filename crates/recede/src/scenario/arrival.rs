//! The scenario's words for the MHE's arrival cost and robust losses, and their meaning in
//! the library ([`ArrivalCost`], [`Loss`]).

use super::{Scenario, Startup};
use crate::mhe::ArrivalCost;
use crate::ocp::Loss;
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

/// `estimator.arrival`: the prior on the first state of the MHE's window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArrivalKind {
    /// No prior: the first state is free (the default with the seed's start-up).
    None,
    /// The seed's fixed diagonal weight from `prior_std`, its mean the previous solution's
    /// estimate of the new first state (the default with the growing start-up).
    Fixed,
    /// A dense prior whose covariance is propagated at every slide by the EKF recursion
    /// along the MHE's own solution ([`ArrivalCost::Filtering`]).
    Filtering,
    /// As `filtering`, the mean following the same EKF step ([`ArrivalCost::Kalman`]).
    Kalman,
    /// The smoothing update: the prior from the previous window's smoothed estimate and
    /// covariance, corrected for the measurements counted twice ([`ArrivalCost::Smoothing`]).
    Smoothing,
}

impl ArrivalKind {
    /// The arrival cost a scenario without `estimator.arrival` gets, today's behaviour:
    /// `fixed` with the growing start-up, `none` with the seed's.
    pub fn default_for(startup: Startup) -> ArrivalKind {
        match startup {
            Startup::Growing => ArrivalKind::Fixed,
            Startup::Seed => ArrivalKind::None,
        }
    }
}

/// The library's arrival cost for `kind`, from the initial `mean` and the diagonal prior
/// `weight` (the scenario's [`Scenario::prior_weight`]). A propagated prior starts from the
/// covariance `diag(1 / weight)`: the weight read as an inverse covariance, as the
/// propagation reads every weight (`prior_std^2` under the `inverse_covariance` weighting).
///
/// The one place a scenario's arrival word becomes an [`ArrivalCost`].
pub fn arrival_cost<const NX: usize>(
    kind: ArrivalKind,
    mean: [f64; NX],
    weight: [f64; NX],
) -> ArrivalCost<NX> {
    let covariance = || SMatrix::from_diagonal(&weight.map(|w| 1.0 / w).into());
    match kind {
        ArrivalKind::None => ArrivalCost::None,
        ArrivalKind::Fixed => ArrivalCost::Fixed { mean, weight },
        ArrivalKind::Filtering => ArrivalCost::Filtering {
            mean,
            covariance: covariance(),
        },
        ArrivalKind::Kalman => ArrivalCost::Kalman {
            mean,
            covariance: covariance(),
        },
        ArrivalKind::Smoothing => ArrivalCost::Smoothing {
            mean,
            covariance: covariance(),
        },
    }
}

impl Scenario {
    /// The MHE's arrival cost: `estimator.arrival`, or its default for the start-up
    /// ([`ArrivalKind::default_for`]).
    pub fn arrival_kind(&self) -> ArrivalKind {
        self.estimator
            .arrival
            .unwrap_or_else(|| ArrivalKind::default_for(self.estimator.startup))
    }

    /// The loss of each measurement output: quadratic, or pseudo-Huber where
    /// `estimator.huber` gives a finite threshold `c` in units of the channel's std.
    ///
    /// The library's threshold is in weighted units (`sqrt(w) |r|`), so `c` becomes
    /// `delta = c * std * sqrt(w)` with the channel's weight `w`
    /// ([`Scenario::measurement_weight`]): the loss bends at a residual of `c` standard
    /// deviations under either weighting.
    pub fn measurement_losses(&self) -> Vec<Loss> {
        let std = self.sensor_std();
        let weight = self.measurement_weight();
        (0..std.len())
            .map(|i| match self.estimator.huber.get(i) {
                Some(&c) if c.is_finite() => Loss::PseudoHuber {
                    delta: c * std[i] * weight[i].sqrt(),
                },
                _ => Loss::Quadratic,
            })
            .collect()
    }
}
