//! State estimators behind one interface, [`Estimator`], for the closed loop: the MHE
//! ([`MheEstimator`]) and the EKF ([`EkfEstimator`]). Their outcomes are typed
//! ([`Outcome`]), and so are the records made from them.
//!
//! Adding an estimator is one file implementing [`Estimator`] plus the line in
//! `scenario/build.rs` that constructs it.

mod ekf;
mod mhe;

pub use ekf::EkfEstimator;
pub use mhe::MheEstimator;

use crate::ekf::EkfError;
use crate::solver::SolveStatus;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// How one solve or update went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// An optimisation ran (the MPC, the MHE) and ended with this status.
    Solved(SolveStatus),
    /// A filter update went through.
    Filtered,
    /// A filter update was refused; the filter was left as it was.
    FilterFailed(FilterFailure),
}

/// Why a filter step was refused (the kinds of [`EkfError`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FilterFailure {
    /// A non-finite number in the input or the result.
    NonFinite,
    /// The innovation covariance is not positive definite.
    SingularInnovation,
    /// Invalid settings or data sizes.
    InvalidInput,
}

impl From<&EkfError> for FilterFailure {
    fn from(e: &EkfError) -> Self {
        match e {
            EkfError::NonFinite(_) => FilterFailure::NonFinite,
            EkfError::SingularInnovation => FilterFailure::SingularInnovation,
            EkfError::InvalidNoise { .. } | EkfError::Length { .. } => FilterFailure::InvalidInput,
        }
    }
}

const STATUSES: [SolveStatus; 8] = [
    SolveStatus::Converged,
    SolveStatus::Acceptable,
    SolveStatus::MaxIterations,
    SolveStatus::TimeLimit,
    SolveStatus::Infeasible,
    SolveStatus::Stalled,
    SolveStatus::NonFinite,
    SolveStatus::InvalidProblem,
];

impl Outcome {
    /// The outcome's name as written in records: the solver status (`converged`,
    /// `max_iterations`, ...), `filtered`, or `filter_non_finite`,
    /// `filter_singular_innovation`, `filter_invalid_input`.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Solved(s) => s.as_str(),
            Outcome::Filtered => "filtered",
            Outcome::FilterFailed(FilterFailure::NonFinite) => "filter_non_finite",
            Outcome::FilterFailed(FilterFailure::SingularInnovation) => {
                "filter_singular_innovation"
            }
            Outcome::FilterFailed(FilterFailure::InvalidInput) => "filter_invalid_input",
        }
    }

    /// The outcome named `name` (see [`Outcome::as_str`]).
    pub fn from_name(name: &str) -> Option<Outcome> {
        let filters = [
            Outcome::Filtered,
            Outcome::FilterFailed(FilterFailure::NonFinite),
            Outcome::FilterFailed(FilterFailure::SingularInnovation),
            Outcome::FilterFailed(FilterFailure::InvalidInput),
        ];
        STATUSES
            .iter()
            .map(|&s| Outcome::Solved(s))
            .chain(filters)
            .find(|o| o.as_str() == name)
    }

    /// Whether the result was used: a converged or acceptable solve, or a filter update.
    pub fn is_usable(self) -> bool {
        match self {
            Outcome::Solved(s) => s.is_usable(),
            Outcome::Filtered => true,
            Outcome::FilterFailed(_) => false,
        }
    }

    /// Whether the step fully succeeded: a converged solve or a filter update.
    pub fn is_converged(self) -> bool {
        matches!(
            self,
            Outcome::Solved(SolveStatus::Converged) | Outcome::Filtered
        )
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for Outcome {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for Outcome {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Outcome::from_name(&name)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown outcome {name:?}")))
    }
}

/// One estimator update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorStep<const NX: usize> {
    /// The estimate of the current state.
    pub estimate: [f64; NX],
    /// How the update went.
    pub outcome: Outcome,
    /// Solver iterations (0 for a closed-form update).
    pub iterations: usize,
    /// Wall-clock time of the update, s.
    pub time_s: f64,
    /// Whether the estimate is a fallback (the model prediction) because the update failed.
    pub fallback: bool,
}

/// `x` with each angle state (`angles[i]`) moved by the multiple of 2 pi that puts it
/// nearest `near[i]`: the shift is `2 pi round((near[i] - x[i]) / 2 pi)`, halves rounded
/// away from zero. Other states, and angle states already on `near`'s branch, are returned
/// unchanged (bit for bit); so is a state whose shift is not finite.
///
/// An estimator whose solution may land on any branch of an angle (the MHE: its window is
/// invariant to a full turn) applies it to keep its estimates continuous.
///
/// ```
/// use recede::estimator::unwrap_angles;
/// use std::f64::consts::PI;
///
/// let x = unwrap_angles([1.0, -3.0], &[1.0 + 2.0 * PI, 3.1], &[false, true]);
/// assert_eq!(x[0], 1.0);
/// assert!((x[1] - (2.0 * PI - 3.0)).abs() < 1e-15);
/// ```
pub fn unwrap_angles<const NX: usize>(
    mut x: [f64; NX],
    near: &[f64; NX],
    angles: &[bool; NX],
) -> [f64; NX] {
    const TURN: f64 = 2.0 * std::f64::consts::PI;
    for i in 0..NX {
        if !angles[i] {
            continue;
        }
        let turns = ((near[i] - x[i]) / TURN).round();
        if turns.is_finite() && turns != 0.0 {
            x[i] += turns * TURN;
        }
    }
    x
}

/// What the closed loop needs from a state estimator of a model with `NX` states and `NU`
/// controls; measurements are slices of the sensors' outputs.
pub trait Estimator<const NX: usize, const NU: usize> {
    /// A short name for labels and record columns (`mhe`, `ekf`).
    fn name(&self) -> &'static str;

    /// Starts from the known initial state `x0` and its measurement `y0`.
    fn start(&mut self, x0: [f64; NX], y0: &[f64]);

    /// Records a step while the ground truth is known (the seed's start-up): the
    /// commanded control, the noise-free measurement after it, and the true state.
    fn observe_known(&mut self, u_cmd: [f64; NU], y: &[f64], x_true: [f64; NX]);

    /// Estimates the state after the commanded control `u_cmd` and the new measurement `y`.
    /// Angle states should stay continuous from one estimate to the next (not jump by a
    /// full turn, see [`unwrap_angles`]): the controller warm-starts from a plan that
    /// began at the previous estimate.
    fn update(&mut self, u_cmd: [f64; NU], y: &[f64]) -> EstimatorStep<NX>;

    /// The current estimate.
    fn estimate(&self) -> [f64; NX];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwrap_angles_moves_only_angle_states_by_whole_turns() {
        use std::f64::consts::PI;
        let angles = [true, false, true, true];
        // Three turns away, a non-angle far away, one already on its branch, one not finite.
        let x = [0.5, 100.0, 1.25, f64::NAN];
        let near = [0.5 + 6.0 * PI + 0.4, -100.0, 1.25 + 0.9 * PI, 2.0];
        let y = unwrap_angles(x, &near, &angles);
        assert!((y[0] - (0.5 + 6.0 * PI)).abs() < 1e-14);
        assert_eq!(y[1].to_bits(), 100.0_f64.to_bits());
        assert_eq!(y[2].to_bits(), 1.25_f64.to_bits());
        assert!(y[3].is_nan());
        // Just past half a turn goes over; just short of it stays.
        let over = unwrap_angles([0.0], &[PI + 1e-9], &[true]);
        assert!((over[0] - 2.0 * PI).abs() < 1e-15);
        let under = unwrap_angles([0.0], &[PI - 1e-9], &[true]);
        assert_eq!(under[0], 0.0);
    }

    #[test]
    fn outcomes_round_trip_through_their_names_and_serde() {
        let all: Vec<Outcome> = STATUSES
            .iter()
            .map(|&s| Outcome::Solved(s))
            .chain([
                Outcome::Filtered,
                Outcome::FilterFailed(FilterFailure::NonFinite),
                Outcome::FilterFailed(FilterFailure::SingularInnovation),
                Outcome::FilterFailed(FilterFailure::InvalidInput),
            ])
            .collect();
        for o in &all {
            assert_eq!(Outcome::from_name(o.as_str()), Some(*o));
            let json = serde_json::to_string(o).unwrap();
            assert_eq!(json, format!("\"{o}\""));
            assert_eq!(serde_json::from_str::<Outcome>(&json).unwrap(), *o);
        }
        assert_eq!(Outcome::from_name("done"), None);
        assert!(serde_json::from_str::<Outcome>("\"done\"").is_err());
        assert!(Outcome::Filtered.is_usable() && Outcome::Filtered.is_converged());
        assert!(!Outcome::FilterFailed(FilterFailure::NonFinite).is_usable());
        assert!(Outcome::Solved(SolveStatus::Acceptable).is_usable());
        assert!(!Outcome::Solved(SolveStatus::Acceptable).is_converged());
    }
}
