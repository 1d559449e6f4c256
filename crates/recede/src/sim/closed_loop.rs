//! The generic closed loop: MPC from the estimate, noisy actuators move the ground truth,
//! the noisy sensors measure it, the estimator turns measurements and commanded controls
//! into the next estimate. Records flow out; nothing here writes files.

use super::record::{
    state_distance, Percentiles, RecordNames, RunRecord, RunSummary, SolveRecord, StepRecord,
};
use super::{SimError, Simulation};
use crate::estimator::{Estimator, EstimatorStep, Outcome};
use crate::model::{Measurement, StepModel};
use crate::mpc::{Mpc, RecedingProblem};
use crate::noise::{NoiseChannels, NoiseError, NoiseSource};
use crate::ocp::TrackingOcp;

/// The state and control reference `(x_ref, u_ref)` at an absolute time (s).
pub type Reference<const NX: usize, const NU: usize> =
    Box<dyn Fn(f64) -> ([f64; NX], [f64; NU]) + Send>;

/// The numbers of a closed-loop run.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig<const NX: usize> {
    /// Sample time, s.
    pub dt: f64,
    /// The estimator's initial estimate, and the initial ground truth unless the noise
    /// draws it (see `draws_start`).
    pub start: [f64; NX],
    /// Whether the truth's first state is `start` plus the noise's start draw
    /// ([`StepNoise::start`](crate::noise::StepNoise::start) of step 0; the noise file then
    /// has `start_<state>` and `y0_<sensor channel>` columns). A noise without a draw
    /// starts the truth at `start`. With a drawn start, the first measurement `y_0`, the
    /// one the estimator starts from, carries the noise of
    /// [`StepNoise::start_sensor`](crate::noise::StepNoise::start_sensor) (unless
    /// `known_steps > 0`, whose start-up measurements are all noise-free); without, or when
    /// the noise has no such draw (a file recorded before it existed), `y_0` is noise-free.
    pub draws_start: bool,
    /// The goal: the run stops once the estimate is within `goal_tolerance` of it.
    pub goal: [f64; NX],
    /// See `goal`; the distance is [`state_distance`].
    pub goal_tolerance: f64,
    /// The most steps the run takes.
    pub max_steps: usize,
    /// Steps `k` with `k + 1 < known_steps` give the estimator the ground truth and
    /// noise-free measurements (the seed's start-up, `known_steps` = the MHE window; `y_0`
    /// is noise-free too); 0 for none.
    pub known_steps: usize,
}

/// Everything a closed-loop run is made of, for a discrete model `F` with `NX` states and
/// `NU` controls (continuous dynamics `M` as [`Discretized<M>`](crate::model::Discretized)),
/// a sensor `H` and a controller problem `P` (the built-in tracking problem of `F` by
/// default): built by `scenario::build`, or by hand for a model of one's own.
pub struct ClosedLoop<F, H, const NX: usize, const NU: usize, P = TrackingOcp<F, NX, NU>> {
    /// The simulated robot: the ground truth moves by `F` over each sample.
    pub plant: F,
    /// The simulated sensors ([`Measurement::simulate_into`]).
    pub sensor: H,
    /// The controller.
    pub controller: Mpc<P, NX, NU>,
    /// The estimator.
    pub estimator: Box<dyn Estimator<NX, NU> + Send>,
    /// What the controller tracks.
    pub reference: Reference<NX, NU>,
    /// Sample time, start, goal, limits.
    pub config: LoopConfig<NX>,
}

impl<F, H, const NX: usize, const NU: usize, P> ClosedLoop<F, H, NX, NU, P>
where
    F: StepModel<NX, NU> + Send,
    H: Measurement<NX> + Send,
    P: RecedingProblem<NX, NU> + Send,
{
    /// The names of the record's vectors.
    pub fn names(&self) -> RecordNames {
        let model = &self.plant;
        RecordNames {
            states: model.state_names(),
            angle_states: model.angle_states().to_vec(),
            controls: model.control_names(),
            outputs: self.sensor.output_names(),
            estimator: self.estimator.name().to_string(),
        }
    }

    /// The names of the noise channels: `d<control>`, then the sensors' noise names.
    pub fn noise_channels(&self) -> NoiseChannels {
        let channels = NoiseChannels::new(&self.plant.control_names(), self.sensor.noise_names());
        if self.config.draws_start {
            channels.with_start(&self.plant.state_names())
        } else {
            channels
        }
    }

    fn set_reference(&mut self, t: f64) {
        let dt = self.config.dt;
        for k in 0..=self.controller.problem().horizon() {
            let (x, u) = (self.reference)(t + k as f64 * dt);
            // Stages 0..=N all exist: this cannot fail.
            let _ = self.controller.set_reference(k, x, u);
        }
    }

    /// Runs the loop with `noise` until the estimate is within the goal tolerance or the
    /// step limit.
    pub fn run_with(&mut self, noise: &mut NoiseSource) -> Result<RunRecord, SimError> {
        let names = self.names();
        let channels = self.noise_channels();
        let ny = self.sensor.outputs();
        let cfg = self.config.clone();
        let angles = self.plant.angle_states();
        let limit = cfg.max_steps;

        // Step 0's noise is drawn before the loop for its start draw; the Gaussian draws
        // are pure functions of the step, so this changes no number.
        let mut first = Some(noise.sample(0)?);
        let mut truth = cfg.start;
        if let Some(offset) = first.as_ref().map(|n| &n.start).filter(|s| !s.is_empty()) {
            if offset.len() != NX {
                return Err(SimError::Noise(NoiseError::Start {
                    expected: NX,
                    got: offset.len(),
                }));
            }
            for i in 0..NX {
                let x = truth[i] + offset[i];
                truth[i] = if angles[i] {
                    crate::model::wrap_angle(x)
                } else {
                    x
                };
            }
        }
        let mut estimate = cfg.start;
        let mut y_clean = vec![0.0; ny];
        self.sensor.simulate_into(&truth, &mut y_clean);
        let mut y_used = y_clean.clone();
        // With a drawn start the experiment is x0 ~ N(start, P0) and every measurement
        // noisy, y_0 included: what the estimators' priors and the Cramér-Rao bound assume.
        let first_noise = first.as_ref().map(|n| &n.start_sensor);
        if let Some(noise) = first_noise.filter(|n| !n.is_empty() && cfg.known_steps == 0) {
            if noise.len() != ny {
                return Err(SimError::Noise(NoiseError::StartSensor {
                    expected: ny,
                    got: noise.len(),
                }));
            }
            for (y, e) in y_used.iter_mut().zip(noise) {
                *y += e;
            }
        }
        self.estimator.start(estimate, &y_used);
        let mut estimator_record: Option<SolveRecord> = None;
        let mut steps = Vec::with_capacity(limit.min(100_000));
        let mut noises = Vec::with_capacity(limit.min(100_000));

        let mut step = 0;
        while step < limit && state_distance(&estimate, &cfg.goal, &angles) > cfg.goal_tolerance {
            let t = step as f64 * cfg.dt;
            self.set_reference(t);
            let plan = self.controller.step(estimate);
            let predicted = self
                .controller
                .predicted_states()
                .iter()
                .map(|x| x.to_vec())
                .collect();
            let n = match first.take() {
                Some(n) => n,
                None => noise.sample(step)?,
            };
            if n.actuator.len() != NU || n.sensor.len() != ny {
                return Err(SimError::Noise(NoiseError::Channels {
                    step,
                    expected: NU + ny,
                    got: n.actuator.len() + n.sensor.len(),
                }));
            }
            let applied: [f64; NU] = std::array::from_fn(|i| plan.control[i] + n.actuator[i]);
            steps.push(StepRecord {
                step,
                t,
                truth: truth.to_vec(),
                estimate: estimate.to_vec(),
                reference: (self.reference)(t).0.to_vec(),
                measurement_clean: y_clean.clone(),
                measurement: y_used.clone(),
                control_commanded: plan.control.to_vec(),
                control_applied: applied.to_vec(),
                mpc: SolveRecord {
                    status: Outcome::Solved(plan.info.status),
                    iterations: plan.info.iterations,
                    time_s: plan.info.solve_time.as_secs_f64(),
                    fallback: plan.fallback,
                },
                estimator: estimator_record.take(),
                predicted,
            });
            noises.push(n);

            // The plant: the ground truth moves with the applied control.
            truth = self.plant.step(&truth, &applied);
            self.sensor.simulate_into(&truth, &mut y_clean);
            if step + 1 < cfg.known_steps {
                y_used.copy_from_slice(&y_clean);
                self.estimator.observe_known(plan.control, &y_used, truth);
                estimate = truth;
            } else {
                let sensor_noise = &noises[step].sensor;
                for i in 0..ny {
                    y_used[i] = y_clean[i] + sensor_noise[i];
                }
                let EstimatorStep {
                    estimate: e,
                    outcome,
                    iterations,
                    time_s,
                    fallback,
                } = self.estimator.update(plan.control, &y_used);
                estimate = e;
                estimator_record = Some(SolveRecord {
                    status: outcome,
                    iterations,
                    time_s,
                    fallback,
                });
            }
            step += 1;
        }

        let summary = summarize(
            &cfg,
            &angles,
            &steps,
            &truth,
            &estimate,
            estimator_record.as_ref(),
        );
        Ok(RunRecord {
            names,
            steps,
            summary,
            noise_channels: channels,
            noise: noises,
            final_truth: truth.to_vec(),
            final_estimate: estimate.to_vec(),
        })
    }
}

impl<F, H, const NX: usize, const NU: usize, P> Simulation for ClosedLoop<F, H, NX, NU, P>
where
    F: StepModel<NX, NU> + Send,
    H: Measurement<NX> + Send,
    P: RecedingProblem<NX, NU> + Send,
{
    fn names(&self) -> RecordNames {
        ClosedLoop::names(self)
    }

    fn noise_channels(&self) -> NoiseChannels {
        ClosedLoop::noise_channels(self)
    }

    fn run(mut self: Box<Self>, noise: &mut NoiseSource) -> Result<RunRecord, SimError> {
        self.run_with(noise)
    }
}

fn summarize<const NX: usize>(
    cfg: &LoopConfig<NX>,
    angles: &[bool; NX],
    steps: &[StepRecord],
    final_truth: &[f64; NX],
    final_estimate: &[f64; NX],
    final_estimator: Option<&SolveRecord>,
) -> RunSummary {
    let mut sq = [0.0; NX];
    let mut count = 0usize;
    let mut estimator_times = Vec::new();
    let mut estimator_iters = Vec::new();
    let mut estimator_fallbacks = 0;
    let mut add = |estimate: &[f64], truth: &[f64], e: &SolveRecord| {
        for i in 0..NX {
            let d = estimate[i] - truth[i];
            let d = if angles[i] {
                crate::model::wrap_angle(d)
            } else {
                d
            };
            sq[i] += d * d;
        }
        count += 1;
        estimator_times.push(e.time_s);
        estimator_iters.push(e.iterations as f64);
        estimator_fallbacks += usize::from(e.fallback);
    };
    for s in steps {
        if let Some(e) = &s.estimator {
            add(&s.estimate, &s.truth, e);
        }
    }
    if let Some(e) = final_estimator {
        add(final_estimate, final_truth, e);
    }
    let rmse = if count > 0 {
        sq.iter().map(|v| (v / count as f64).sqrt()).collect()
    } else {
        vec![0.0; NX]
    };
    let mpc_times: Vec<f64> = steps.iter().map(|s| s.mpc.time_s).collect();
    let mpc_iters: Vec<f64> = steps.iter().map(|s| s.mpc.iterations as f64).collect();
    let final_estimate_distance = state_distance(final_estimate, &cfg.goal, angles);
    RunSummary {
        steps: steps.len(),
        reached_goal: final_estimate_distance <= cfg.goal_tolerance,
        final_time: steps.len() as f64 * cfg.dt,
        final_estimate_distance,
        final_truth_distance: state_distance(final_truth, &cfg.goal, angles),
        rmse,
        mpc_time: Percentiles::of(&mpc_times),
        estimator_time: Percentiles::of(&estimator_times),
        mpc_iterations: Percentiles::of(&mpc_iters),
        estimator_iterations: Percentiles::of(&estimator_iters),
        mpc_fallbacks: steps.iter().filter(|s| s.mpc.fallback).count(),
        estimator_fallbacks,
    }
}
