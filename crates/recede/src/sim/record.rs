//! What a closed-loop run leaves behind: one [`StepRecord`] per sample, and a
//! [`RunSummary`]. Reports (CSV, JSON, figures, animation) read only these types.

use serde::{Deserialize, Serialize};

/// How one solve of the controller or the estimator went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolveRecord {
    /// The solver status, as its `Display` text (`converged`, `max_iterations`, ...).
    pub status: String,
    /// Interior-point iterations.
    pub iterations: usize,
    /// Wall-clock time of the solve in seconds.
    pub time_s: f64,
    /// Whether the loop used a fallback (the shifted previous plan, or the model
    /// prediction) instead of this solve's result.
    pub fallback: bool,
}

/// One sample of a closed-loop run, at time `t = step * dt`.
///
/// The MPC at this step planned from `estimate` and commanded `control_commanded`; the robot
/// received `control_applied`. `measurement` was taken of `truth` at this step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Step index, from 0.
    pub step: usize,
    /// Time in seconds.
    pub t: f64,
    /// Ground-truth state `[px, py, theta]`.
    pub truth: [f64; 3],
    /// The state the controller used: the estimator's output (or the ground truth while the
    /// seed's start-up assumes it known).
    pub estimate: [f64; 3],
    /// The reference state at this step (the goal, or the tracking reference).
    pub reference: [f64; 3],
    /// Noise-free measurement `[range, bearing]` of the ground truth.
    pub measurement_clean: [f64; 2],
    /// The measurement the estimator received (noisy; noise-free during the seed start-up).
    pub measurement: [f64; 2],
    /// The control the MPC commanded `[v, omega]`.
    pub control_commanded: [f64; 2],
    /// The control the robot received (commanded plus actuator noise).
    pub control_applied: [f64; 2],
    /// The MPC solve of this step.
    pub mpc: SolveRecord,
    /// The estimator solve that produced `estimate` (`None` while no estimator ran).
    pub estimator: Option<SolveRecord>,
    /// The MPC's predicted states over its horizon, `N + 1` of them, from `estimate`.
    pub predicted: Vec<[f64; 3]>,
}

/// Median, 90th percentile and maximum of a set of samples.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Maximum.
    pub max: f64,
}

impl Percentiles {
    /// Percentiles of `samples` (all zero when empty). NaNs sort last.
    pub fn of(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        let mut v = samples.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let at = |q: f64| {
            let idx = ((v.len() - 1) as f64 * q).round() as usize;
            v[idx]
        };
        Self {
            median: at(0.5),
            p90: at(0.9),
            max: v[v.len() - 1],
        }
    }
}

/// The outcome of a closed-loop run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Steps taken (controls applied).
    pub steps: usize,
    /// Whether the estimate came within the goal tolerance before the time limit.
    pub reached_goal: bool,
    /// Time at which the run stopped, s.
    pub final_time: f64,
    /// Distance from the final estimate to the goal (the stop criterion).
    pub final_estimate_distance: f64,
    /// Distance from the final ground truth to the goal.
    pub final_truth_distance: f64,
    /// Root-mean-square estimation error per state over the steps where an estimator ran.
    pub rmse: [f64; 3],
    /// MPC solve times, s.
    pub mpc_time: Percentiles,
    /// Estimator solve times, s.
    pub estimator_time: Percentiles,
    /// MPC iterations: median, p90, max.
    pub mpc_iterations: Percentiles,
    /// Estimator iterations: median, p90, max.
    pub estimator_iterations: Percentiles,
    /// Steps where the MPC fell back to its shifted previous plan.
    pub mpc_fallbacks: usize,
    /// Steps where the estimator fell back to the model prediction.
    pub estimator_fallbacks: usize,
}
