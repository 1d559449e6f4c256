//! A scenario's MPC and estimator one step at a time, behind interfaces sized at run time:
//! the objects a loop written elsewhere (the `plan` command, Python, a simulator bridge)
//! calls instead of [`super::build`]'s closed loop.
//!
//! Both are built by the same functions as the closed loop ([`super::build::mpc`],
//! [`super::build::estimator`], [`super::build::sensors`]), so stepping them with a run's
//! own inputs reproduces that run: [`Planner::plan_at`] along the run's estimates and
//! times gives its commands, and [`StepEstimator`] fed the run's commanded controls and
//! measurements gives its estimates.
//!
//! ```
//! use recede::scenario::{build_estimator, build_planner, Scenario};
//! use recede::solver::SolverSettings;
//!
//! let seed = Scenario::builtin("seed").unwrap();
//! let mut mpc = build_planner(&seed, SolverSettings::default()).unwrap();
//! let plan = mpc.plan_at(&[0.0, 0.0, 0.0], 0.0);
//! assert_eq!(plan.control.len(), 2);
//!
//! let mut mhe = build_estimator(&seed, SolverSettings::default()).unwrap();
//! assert_eq!(mhe.name(), "mhe");
//! let y = mhe.measure(&[0.0, 0.0, 0.0]).unwrap();
//! let step = mhe.update(&plan.control, &y).unwrap();
//! assert_eq!(step.estimate.len(), 3);
//! ```

use super::build::{self, reference, visit_model, ModelVisitor};
use super::{Scenario, Startup};
use crate::estimator::{Estimator, EstimatorStep, Outcome};
use crate::model::{Measurement, SensorSuite, StepModel};
use crate::mpc::TrackingMpc;
use crate::ocp::Ocp;
use crate::sim::{Reference, SimError};
use crate::solver::{SolveInfo, SolverSettings};

/// One MPC plan, sized at run time.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The control to apply now.
    pub control: Vec<f64>,
    /// The solve.
    pub info: SolveInfo,
    /// Whether `control` is a fallback instead of this solve's result.
    pub fallback: bool,
    /// The `N + 1` planned states.
    pub states: Vec<Vec<f64>>,
    /// The `N` planned controls.
    pub controls: Vec<Vec<f64>>,
}

/// A scenario's MPC behind a run-time-sized interface (what `recede plan` solves), warm
/// started from its previous plan.
pub trait Planner: Send {
    /// Plans from the state `x` (one entry per model state) with the scenario's reference
    /// at time 0 (a stabilisation scenario's goal).
    fn plan(&mut self, x: &[f64]) -> Plan {
        self.plan_at(x, 0.0)
    }

    /// Plans from the state `x` at time `t` (s): stage `k` tracks the scenario's reference
    /// at `t + k dt`, as the closed loop's step at time `t` does.
    fn plan_at(&mut self, x: &[f64], t: f64) -> Plan;
}

/// The tracking MPC of a scenario with its reference function.
struct ScenarioPlanner<F, const NX: usize, const NU: usize> {
    mpc: TrackingMpc<F, NX, NU>,
    reference: Reference<NX, NU>,
    dt: f64,
}

impl<F, const NX: usize, const NU: usize> Planner for ScenarioPlanner<F, NX, NU>
where
    F: StepModel<NX, NU> + Send,
{
    fn plan_at(&mut self, x: &[f64], t: f64) -> Plan {
        for k in 0..=self.mpc.problem().horizon() {
            let (xr, ur) = (self.reference)(t + k as f64 * self.dt);
            // Stages 0..=N all exist: this cannot fail.
            let _ = self.mpc.set_reference(k, xr, ur);
        }
        let step = self.mpc.step(array(x));
        Plan {
            control: step.control.to_vec(),
            info: step.info,
            fallback: step.fallback,
            states: self
                .mpc
                .predicted_states()
                .iter()
                .map(|v| v.to_vec())
                .collect(),
            controls: self
                .mpc
                .planned_controls()
                .iter()
                .map(|v| v.to_vec())
                .collect(),
        }
    }
}

/// The first `N` entries of `v` (the caller has checked the length).
fn array<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(0.0))
}

struct PlannerVisitor<'a> {
    scenario: &'a Scenario,
    settings: SolverSettings,
}

impl ModelVisitor for PlannerVisitor<'_> {
    type Output = Box<dyn Planner>;
    fn visit<F, const NX: usize, const NU: usize>(self, model: F) -> Result<Self::Output, SimError>
    where
        F: StepModel<NX, NU> + Clone + Send + 'static,
    {
        let s = self.scenario;
        Ok(Box::new(ScenarioPlanner {
            mpc: build::mpc::<_, NX, NU>(model, s, self.settings)?,
            reference: Box::new(reference::<NX, NU>(s)),
            dt: s.dt,
        }))
    }
}

/// The MPC of `scenario` (which must be valid), for plans one at a time.
pub fn build_planner(
    scenario: &Scenario,
    settings: SolverSettings,
) -> Result<Box<dyn Planner>, SimError> {
    visit_model(scenario, PlannerVisitor { scenario, settings })
}

/// A vector of the wrong length or with a non-finite entry handed to a [`StepEstimator`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name}: {reason}")]
pub struct StepInputError {
    /// The argument (`x`, `u`, `y`) or its entry (`y[2]`).
    pub name: String,
    /// What is wrong, with the value.
    pub reason: String,
}

fn check(name: &str, v: &[f64], expected: usize, what: &str) -> Result<(), StepInputError> {
    if v.len() != expected {
        return Err(StepInputError {
            name: name.to_string(),
            reason: format!("expected {expected} {what}, got {}", v.len()),
        });
    }
    match v.iter().position(|e| !e.is_finite()) {
        Some(i) => Err(StepInputError {
            name: format!("{name}[{i}]"),
            reason: format!("must be finite, got {}", v[i]),
        }),
        None => Ok(()),
    }
}

/// One estimator update, sized at run time.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateStep {
    /// The estimate of the current state.
    pub estimate: Vec<f64>,
    /// How the update went (the solver status of an MHE, `filtered` for an EKF update).
    pub outcome: Outcome,
    /// Solver iterations (0 for a closed-form update).
    pub iterations: usize,
    /// Wall-clock time of the update, s.
    pub time_s: f64,
    /// Whether the estimate is a fallback (the model prediction) because the update failed.
    pub fallback: bool,
}

/// A scenario's estimator (its MHE or EKF, as `estimator.kind` says) behind a
/// run-time-sized interface, started as the closed loop starts it: at the scenario's
/// start with the noise-free measurement of it.
pub trait StepEstimator: Send {
    /// `mhe` or `ekf`.
    fn name(&self) -> &'static str;
    /// The model's number of states.
    fn num_states(&self) -> usize;
    /// The model's number of controls.
    fn num_controls(&self) -> usize;
    /// The sensors' number of outputs.
    fn num_outputs(&self) -> usize;
    /// How many updates after the start the closed loop feeds the ground truth instead
    /// ([`StepEstimator::observe_known`]): the MHE window less one under
    /// `startup = "seed"`, 0 otherwise.
    fn known_updates(&self) -> usize;
    /// The noise-free measurement of the state `x`.
    fn measure(&self, x: &[f64]) -> Result<Vec<f64>, StepInputError>;
    /// Starts again from the known state `x0` and its measurement `y0`.
    fn start(&mut self, x0: &[f64], y0: &[f64]) -> Result<(), StepInputError>;
    /// Records a sample while the ground truth is known: the control commanded over it,
    /// the measurement after it and the true state after it (which becomes the estimate).
    fn observe_known(&mut self, u: &[f64], y: &[f64], x_true: &[f64])
        -> Result<(), StepInputError>;
    /// Estimates the state after the control `u` commanded over the last sample and the
    /// new measurement `y`.
    fn update(&mut self, u: &[f64], y: &[f64]) -> Result<EstimateStep, StepInputError>;
    /// The current estimate.
    fn estimate(&self) -> Vec<f64>;
}

struct ScenarioEstimator<const NX: usize, const NU: usize> {
    estimator: Box<dyn Estimator<NX, NU> + Send>,
    sensors: SensorSuite,
    known_updates: usize,
}

impl<const NX: usize, const NU: usize> ScenarioEstimator<NX, NU> {
    fn ny(&self) -> usize {
        Measurement::<NX>::outputs(&self.sensors)
    }
}

impl<const NX: usize, const NU: usize> StepEstimator for ScenarioEstimator<NX, NU> {
    fn name(&self) -> &'static str {
        self.estimator.name()
    }
    fn num_states(&self) -> usize {
        NX
    }
    fn num_controls(&self) -> usize {
        NU
    }
    fn num_outputs(&self) -> usize {
        self.ny()
    }
    fn known_updates(&self) -> usize {
        self.known_updates
    }
    fn measure(&self, x: &[f64]) -> Result<Vec<f64>, StepInputError> {
        check("x", x, NX, "states")?;
        let mut y = vec![0.0; self.ny()];
        self.sensors.simulate_into(&array::<NX>(x), &mut y);
        Ok(y)
    }
    fn start(&mut self, x0: &[f64], y0: &[f64]) -> Result<(), StepInputError> {
        check("x0", x0, NX, "states")?;
        check("y0", y0, self.ny(), "outputs")?;
        self.estimator.start(array(x0), y0);
        Ok(())
    }
    fn observe_known(
        &mut self,
        u: &[f64],
        y: &[f64],
        x_true: &[f64],
    ) -> Result<(), StepInputError> {
        check("u", u, NU, "controls")?;
        check("y", y, self.ny(), "outputs")?;
        check("x_true", x_true, NX, "states")?;
        self.estimator.observe_known(array(u), y, array(x_true));
        Ok(())
    }
    fn update(&mut self, u: &[f64], y: &[f64]) -> Result<EstimateStep, StepInputError> {
        check("u", u, NU, "controls")?;
        check("y", y, self.ny(), "outputs")?;
        let EstimatorStep {
            estimate,
            outcome,
            iterations,
            time_s,
            fallback,
        } = self.estimator.update(array(u), y);
        Ok(EstimateStep {
            estimate: estimate.to_vec(),
            outcome,
            iterations,
            time_s,
            fallback,
        })
    }
    fn estimate(&self) -> Vec<f64> {
        self.estimator.estimate().to_vec()
    }
}

struct EstimatorVisitor<'a> {
    scenario: &'a Scenario,
    settings: SolverSettings,
}

impl ModelVisitor for EstimatorVisitor<'_> {
    type Output = Box<dyn StepEstimator>;
    fn visit<F, const NX: usize, const NU: usize>(self, model: F) -> Result<Self::Output, SimError>
    where
        F: StepModel<NX, NU> + Clone + Send + 'static,
    {
        let s = self.scenario;
        let sensors = build::try_sensors(s).map_err(|e| {
            SimError::from(crate::solver::SettingsError {
                field: "sensors",
                reason: e.to_string(),
            })
        })?;
        let estimator = build::estimator::<_, NX, NU>(model, sensors.clone(), s, self.settings)?;
        let known_updates = if s.estimator.startup == Startup::Seed {
            s.estimator.horizon.saturating_sub(1)
        } else {
            0
        };
        let mut out = ScenarioEstimator {
            estimator,
            sensors,
            known_updates,
        };
        let start: [f64; NX] = array(&s.start);
        let y0 = out
            .measure(&start)
            .map_err(|e| SimError::Estimator(e.to_string()))?;
        out.estimator.start(start, &y0);
        Ok(Box::new(out))
    }
}

/// The estimator of `scenario` (which must be valid), started at the scenario's start with
/// the noise-free measurement of it, as the closed loop starts it.
pub fn build_estimator(
    scenario: &Scenario,
    settings: SolverSettings,
) -> Result<Box<dyn StepEstimator>, SimError> {
    visit_model(scenario, EstimatorVisitor { scenario, settings })
}
