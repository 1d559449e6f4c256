//! The closed loop: MPC from the estimate, noisy actuators move the ground truth, the noisy
//! sensor measures it, the estimator turns measurements and commanded controls into the
//! next estimate. Records flow out; nothing here writes files.

use super::estimator::{measure, state_distance, EstimatorStep, MheEstimator, StateEstimator};
use super::noise::{NoiseError, NoiseSource, StepNoise};
use super::record::{Percentiles, RunSummary, SolveRecord, StepRecord};
use crate::model::{wrap_angle, Discretized, Unicycle};
use crate::mpc::Mpc;
use crate::ocp::TrackingOcp;
use crate::scenario::{EstimatorKind, Scenario, Startup};
use crate::solver::{SettingsError, SolverSettings};

/// Why a run could not be carried out (bad input found while running).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The noise source failed (e.g. a replay file shorter than the run).
    #[error("noise: {0}")]
    Noise(#[from] NoiseError),
    /// Invalid solver settings.
    #[error("{0}")]
    Settings(#[from] SettingsError),
    /// The scenario asks for an estimator this build cannot construct.
    #[error("estimator.kind: {0}")]
    Estimator(String),
}

/// Solver settings for the two problems of the loop.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoopSettings {
    /// The MPC's solver.
    pub mpc: SolverSettings,
    /// The MHE's solver.
    pub estimator: SolverSettings,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// One record per control step.
    pub steps: Vec<StepRecord>,
    /// The outcome.
    pub summary: RunSummary,
    /// The noise drawn at every step (replayable with `NoiseSource::Replay`).
    pub noise: Vec<StepNoise>,
    /// Ground truth at the end of the run.
    pub final_truth: [f64; 3],
    /// Estimate at the end of the run.
    pub final_estimate: [f64; 3],
}

/// Builds the scenario's MPC.
pub fn build_mpc(
    scenario: &Scenario,
    settings: SolverSettings,
) -> Result<Mpc<Unicycle, 3, 2>, SettingsError> {
    let model = Discretized::new(Unicycle, scenario.dt, scenario.integrator);
    let m = &scenario.mpc;
    let mut ocp = TrackingOcp::new(
        model,
        m.horizon,
        scenario.goal,
        scenario.goal_control,
        m.state_weight,
        m.control_weight,
    );
    ocp.terminal_weight = m.terminal_weight;
    ocp.state_bounds = m.state_bounds();
    ocp.control_bounds = m.control_bounds();
    ocp.obstacles = scenario.obstacle_constraints();
    Mpc::new(ocp, settings)
}

/// Sets the MPC's reference for the plan made at time `t`.
pub fn set_reference(mpc: &mut Mpc<Unicycle, 3, 2>, scenario: &Scenario, t: f64) {
    let dt = scenario.dt;
    let ocp = mpc.problem_mut();
    for (k, r) in ocp.state_ref.iter_mut().enumerate() {
        *r = scenario.reference_at(t + k as f64 * dt).0;
    }
    for (k, r) in ocp.control_ref.iter_mut().enumerate() {
        *r = scenario.reference_at(t + k as f64 * dt).1;
    }
}

/// Builds the scenario's estimator.
pub fn build_estimator(
    scenario: &Scenario,
    settings: SolverSettings,
) -> Result<Box<dyn StateEstimator + Send>, SimError> {
    match scenario.estimator.kind {
        EstimatorKind::Mhe => Ok(Box::new(MheEstimator::new(scenario, settings)?)),
        EstimatorKind::Ekf => Ok(Box::new(
            super::ekf_estimator::EkfEstimator::new(scenario)
                .map_err(|e| SimError::Estimator(e.to_string()))?,
        )),
    }
}

/// Runs `scenario` in closed loop with `noise`, until the estimate is within the goal
/// tolerance or the time limit.
pub fn run(
    scenario: &Scenario,
    noise: &mut NoiseSource,
    settings: &LoopSettings,
) -> Result<RunOutput, SimError> {
    let mut mpc = build_mpc(scenario, settings.mpc.clone())?;
    let mut estimator = build_estimator(scenario, settings.estimator.clone())?;
    let plant = Discretized::new(Unicycle, scenario.dt, scenario.integrator);
    let window = scenario.estimator.horizon;
    let seed_startup = scenario.estimator.startup == Startup::Seed;
    let limit = scenario.steps_limit();

    let mut truth = scenario.start;
    let mut estimate = scenario.start;
    let mut y_clean = measure(&truth);
    let mut y_used = y_clean;
    estimator.start(estimate, y_used);
    let mut estimator_record: Option<SolveRecord> = None;
    let mut steps = Vec::with_capacity(limit.min(100_000));
    let mut noises = Vec::with_capacity(limit.min(100_000));

    let mut step = 0;
    while step < limit && state_distance(&estimate, &scenario.goal) > scenario.goal_tolerance {
        let t = step as f64 * scenario.dt;
        set_reference(&mut mpc, scenario, t);
        let plan = mpc.step(estimate);
        let predicted = mpc.predicted_states();
        let n = noise.sample(step)?;
        noises.push(n);
        let applied = [plan.control[0] + n.dv, plan.control[1] + n.domega];
        steps.push(StepRecord {
            step,
            t,
            truth,
            estimate,
            reference: scenario.reference_at(t).0,
            measurement_clean: y_clean,
            measurement: y_used,
            control_commanded: plan.control,
            control_applied: applied,
            mpc: SolveRecord {
                status: plan.info.status.to_string(),
                iterations: plan.info.iterations,
                time_s: plan.info.solve_time.as_secs_f64(),
                fallback: plan.fallback,
            },
            estimator: estimator_record.take(),
            predicted,
        });

        // The plant: the ground truth moves with the applied control.
        truth = plant.step(&truth, &applied);
        y_clean = measure(&truth);
        if seed_startup && step + 1 < window {
            y_used = y_clean;
            estimator.observe_known(plan.control, y_used, truth);
            estimate = truth;
        } else {
            y_used = [y_clean[0] + n.dr, y_clean[1] + n.dalpha];
            let EstimatorStep {
                estimate: e,
                status,
                iterations,
                time_s,
                fallback,
            } = estimator.update(plan.control, y_used);
            estimate = e;
            estimator_record = Some(SolveRecord {
                status: status.to_string(),
                iterations,
                time_s,
                fallback,
            });
        }
        step += 1;
    }

    let summary = summarize(
        scenario,
        &steps,
        &truth,
        &estimate,
        estimator_record.as_ref(),
    );
    Ok(RunOutput {
        steps,
        summary,
        noise: noises,
        final_truth: truth,
        final_estimate: estimate,
    })
}

fn summarize(
    scenario: &Scenario,
    steps: &[StepRecord],
    final_truth: &[f64; 3],
    final_estimate: &[f64; 3],
    final_estimator: Option<&SolveRecord>,
) -> RunSummary {
    let mut sq = [0.0; 3];
    let mut count = 0usize;
    let mut estimator_times = Vec::new();
    let mut estimator_iters = Vec::new();
    let mut estimator_fallbacks = 0;
    for s in steps {
        if let Some(e) = &s.estimator {
            let d = [
                s.estimate[0] - s.truth[0],
                s.estimate[1] - s.truth[1],
                wrap_angle(s.estimate[2] - s.truth[2]),
            ];
            for i in 0..3 {
                sq[i] += d[i] * d[i];
            }
            count += 1;
            estimator_times.push(e.time_s);
            estimator_iters.push(e.iterations as f64);
            estimator_fallbacks += usize::from(e.fallback);
        }
    }
    if let Some(e) = final_estimator {
        let d = [
            final_estimate[0] - final_truth[0],
            final_estimate[1] - final_truth[1],
            wrap_angle(final_estimate[2] - final_truth[2]),
        ];
        for i in 0..3 {
            sq[i] += d[i] * d[i];
        }
        count += 1;
        estimator_times.push(e.time_s);
        estimator_iters.push(e.iterations as f64);
        estimator_fallbacks += usize::from(e.fallback);
    }
    let rmse = if count > 0 {
        sq.map(|v| (v / count as f64).sqrt())
    } else {
        [0.0; 3]
    };
    let mpc_times: Vec<f64> = steps.iter().map(|s| s.mpc.time_s).collect();
    let mpc_iters: Vec<f64> = steps.iter().map(|s| s.mpc.iterations as f64).collect();
    let final_estimate_distance = state_distance(final_estimate, &scenario.goal);
    RunSummary {
        steps: steps.len(),
        reached_goal: final_estimate_distance <= scenario.goal_tolerance,
        final_time: steps.len() as f64 * scenario.dt,
        final_estimate_distance,
        final_truth_distance: state_distance(final_truth, &scenario.goal),
        rmse,
        mpc_time: Percentiles::of(&mpc_times),
        estimator_time: Percentiles::of(&estimator_times),
        mpc_iterations: Percentiles::of(&mpc_iters),
        estimator_iterations: Percentiles::of(&estimator_iters),
        mpc_fallbacks: steps.iter().filter(|s| s.mpc.fallback).count(),
        estimator_fallbacks,
    }
}
