//! What a closed-loop run leaves behind: a [`RunRecord`] with one [`StepRecord`] per
//! sample and a [`RunSummary`]. Reports (CSV, JSON, figures, animation) read only these
//! types. Vectors are sized at run time and named by [`RecordNames`] (from the model's and
//! the sensors' declared names), so that reports work for any model and sensor list.

use crate::estimator::Outcome;
use crate::noise::{NoiseChannels, StepNoise};
use serde::{Deserialize, Serialize};

/// How one solve of the controller or the estimator went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolveRecord {
    /// How it ended (written as `converged`, `max_iterations`, `filtered`, ...).
    pub status: Outcome,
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
    /// Ground-truth state (named by [`RecordNames::states`]).
    pub truth: Vec<f64>,
    /// The state the controller used: the estimator's output (or the ground truth while the
    /// seed's start-up assumes it known).
    pub estimate: Vec<f64>,
    /// The reference state at this step (the goal, or the tracking reference).
    pub reference: Vec<f64>,
    /// Noise-free measurement of the ground truth (named by [`RecordNames::outputs`]).
    pub measurement_clean: Vec<f64>,
    /// The measurement the estimator received (noisy; noise-free during the seed start-up).
    pub measurement: Vec<f64>,
    /// The control the MPC commanded (named by [`RecordNames::controls`]).
    pub control_commanded: Vec<f64>,
    /// The control the robot received (commanded plus actuator noise).
    pub control_applied: Vec<f64>,
    /// The MPC solve of this step.
    pub mpc: SolveRecord,
    /// The estimator solve that produced `estimate` (`None` while no estimator ran).
    pub estimator: Option<SolveRecord>,
    /// The MPC's predicted states over its horizon, `N + 1` of them, from `estimate`.
    pub predicted: Vec<Vec<f64>>,
}

/// The names of a run's vectors, from the model's and the sensors' declarations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordNames {
    /// The model's states (`px`, `py`, `theta` for the unicycle).
    pub states: Vec<String>,
    /// Which states are angles.
    pub angle_states: Vec<bool>,
    /// The model's controls (`v`, `omega`).
    pub controls: Vec<String>,
    /// The sensors' outputs, in sensor order (`range`, `bearing`).
    pub outputs: Vec<String>,
    /// The estimator that ran (`mhe`, `ekf`).
    pub estimator: String,
}

impl RecordNames {
    /// The columns of a step table in record order: `step`, `t`, `truth_<state>`,
    /// `est_<state>`, `ref_<state>`, `<output>_clean`, `<output>_meas`, `<control>_cmd`,
    /// `<control>_applied`, `mpc_status`, `mpc_iterations`, `mpc_fallback`, and the same
    /// three for the estimator, prefixed `mhe_` (the column prefix of every estimator, so
    /// that tables of different estimators line up).
    pub fn step_columns(&self) -> Vec<String> {
        let mut c = vec!["step".to_string(), "t".to_string()];
        for prefix in ["truth", "est", "ref"] {
            c.extend(self.states.iter().map(|s| format!("{prefix}_{s}")));
        }
        for suffix in ["clean", "meas"] {
            c.extend(self.outputs.iter().map(|o| format!("{o}_{suffix}")));
        }
        for suffix in ["cmd", "applied"] {
            c.extend(self.controls.iter().map(|u| format!("{u}_{suffix}")));
        }
        for solver in ["mpc", "mhe"] {
            for field in ["status", "iterations", "fallback"] {
                c.push(format!("{solver}_{field}"));
            }
        }
        c
    }
}

/// The distance between two states: the Euclidean norm of their difference, angle
/// components wrapped to (-pi, pi].
pub fn state_distance(a: &[f64], b: &[f64], angles: &[bool]) -> f64 {
    let mut sum = 0.0;
    for i in 0..a.len() {
        let d = a[i] - b[i];
        let d = if angles.get(i) == Some(&true) {
            crate::model::wrap_angle(d)
        } else {
            d
        };
        sum += d * d;
    }
    sum.sqrt()
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// The names of the vectors.
    pub names: RecordNames,
    /// One record per control step.
    pub steps: Vec<StepRecord>,
    /// The outcome.
    pub summary: RunSummary,
    /// The names of the noise channels.
    pub noise_channels: NoiseChannels,
    /// The noise drawn at every step (replayable with `NoiseSource::Replay`).
    pub noise: Vec<StepNoise>,
    /// Ground truth at the end of the run.
    pub final_truth: Vec<f64>,
    /// Estimate at the end of the run.
    pub final_estimate: Vec<f64>,
}

impl RunRecord {
    /// The distance between the final estimate and the final ground truth (see
    /// [`state_distance`]).
    pub fn final_estimation_error(&self) -> f64 {
        state_distance(
            &self.final_estimate,
            &self.final_truth,
            &self.names.angle_states,
        )
    }
}

/// The former name of [`RunRecord`].
pub type RunOutput = RunRecord;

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
    /// Root-mean-square estimation error per state over the steps where an estimator ran
    /// (angle errors wrapped).
    pub rmse: Vec<f64>,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_seed_step_columns_are_the_seed_header() {
        let names = RecordNames {
            states: ["px", "py", "theta"].map(String::from).to_vec(),
            angle_states: vec![false, false, true],
            controls: ["v", "omega"].map(String::from).to_vec(),
            outputs: ["range", "bearing"].map(String::from).to_vec(),
            estimator: "mhe".into(),
        };
        assert_eq!(
            names.step_columns().join(","),
            "step,t,truth_px,truth_py,truth_theta,est_px,est_py,est_theta,ref_px,ref_py,\
             ref_theta,range_clean,bearing_clean,range_meas,bearing_meas,v_cmd,omega_cmd,\
             v_applied,omega_applied,mpc_status,mpc_iterations,mpc_fallback,mhe_status,\
             mhe_iterations,mhe_fallback"
        );
    }

    #[test]
    fn distances_wrap_angles() {
        let angles = [false, true];
        let d = state_distance(
            &[3.0, std::f64::consts::PI - 0.1],
            &[0.0, -std::f64::consts::PI + 0.1],
            &angles,
        );
        assert!((d - (9.0f64 + 0.04).sqrt()).abs() < 1e-12, "{d}");
        assert_eq!(state_distance(&[1.0, 0.0], &[1.0, 0.0], &angles), 0.0);
    }
}
