//! Building: a validated [`Scenario`] becomes a model, its sensors, the plant, the MPC and
//! the estimator, assembled into a [`ClosedLoop`] and handed out as a [`Simulation`].
//!
//! The model kind is dispatched on once, here, to a loop monomorphised for its dimensions:
//! the built-in models come from their list in `model/mod.rs` (one entry per model), so
//! adding a model is its file plus that entry (code elsewhere reaches the models through
//! [`visit_model`]). Everything below the dispatch takes the scenario's *discrete* model
//! (a [`StepModel`]): a continuous model discretised with the scenario's `dt` and
//! `integrator`, or an equation model's `next = [...]` map as it is.

use super::components::new_model;
use super::equations::with_dims;
use super::{EstimatorKind, ModelConfig, Scenario, SensorConfig, Startup};
use crate::ekf::ExtendedKalman;
use crate::estimator::{EkfEstimator, Estimator, MheEstimator};
use crate::mhe::MovingHorizon;
use crate::model::equations::EquationStep;
use crate::model::{
    builtin_models, Discretized, Heading, PositionFix, RangeBearing, Sensor, SensorSuite, StepModel,
};
use crate::mpc::{Mpc, TrackingMpc};
use crate::noise::NoiseSource;
use crate::ocp::{Bounds, MheProblem, TrackingOcp};
use crate::sim::{ClosedLoop, LoopConfig, LoopSettings, RunRecord, SimError, Simulation};
use crate::solver::{SettingsError, SolverSettings};

/// Calls `$body` with `$model` bound to the scenario's discrete model, `$nx` and `$nu` to
/// its dimensions: one arm per entry of `builtin_models!` (discretised with the scenario's
/// `dt` and `integrator`). An equation model of either kind is one [`EquationStep`],
/// dispatched on its dimensions over the table of [`with_dims`].
macro_rules! with_model {
    ($scenario:expr, $model:ident, $nx:ident, $nu:ident => $body:expr) => {
        builtin_models!(match_model!($scenario, $model, $nx, $nu, $body))
    };
}

/// The match of [`with_model`] over the entries of `builtin_models!`.
macro_rules! match_model {
    (($scenario:expr, $model:ident, $nx:ident, $nu:ident, $body:expr)
        $($(#[$doc:meta])* $file:ident::$ty:ident = $kind:literal [$n:literal, $m:literal]
        { $($(#[$pdoc:meta])* $p:ident),* }),* $(,)?) => {{
        let scenario: &Scenario = $scenario;
        let (dt, integrator) = (scenario.dt, scenario.integrator);
        match &scenario.model {
            $(ModelConfig::$ty { $($p),* } => {
                built!(
                    Discretized::new(new_model!($ty [$($p),*]), dt, integrator),
                    $n, $m, $model, $nx, $nu => $body
                )
            })*
            ModelConfig::Equations(e) => match e.compile() {
                Ok(m) => with_dims!(m.num_states(), m.num_controls(), $nx, $nu,
                    Err(model_error(format!(
                        "an equation model has at most {} states and {} controls",
                        super::MAX_EQUATION_STATES,
                        super::MAX_EQUATION_CONTROLS
                    ))
                    .into()) => {
                    match EquationStep::<$nx, $nu>::from_model(m, dt, integrator) {
                        Ok($model) => $body,
                        Err(err) => Err(model_error(err.to_string()).into()),
                    }
                }),
                Err(err) => Err(model_error(err.to_string()).into()),
            },
        }
    }};
}

/// One model of fixed dimensions.
macro_rules! built {
    ($value:expr, $n:literal, $m:literal, $model:ident, $nx:ident, $nu:ident => $body:expr) => {{
        const $nx: usize = $n;
        const $nu: usize = $m;
        let $model = $value;
        $body
    }};
}

/// The model could not be built (only for a scenario that skipped validation).
fn model_error(reason: String) -> SettingsError {
    SettingsError {
        field: "model",
        reason,
    }
}

/// The closed loop of `scenario` (which must be valid: [`Scenario::validate`]).
pub fn build(
    scenario: &Scenario,
    settings: &LoopSettings,
) -> Result<Box<dyn Simulation>, SimError> {
    with_model!(scenario, model, NX, NU => {
        Ok(Box::new(closed_loop::<_, NX, NU>(model, scenario, settings)?))
    })
}

/// Builds and runs the closed loop of `scenario` with `noise`.
pub fn run(
    scenario: &Scenario,
    noise: &mut NoiseSource,
    settings: &LoopSettings,
) -> Result<RunRecord, SimError> {
    build(scenario, settings)?.run(noise)
}

/// Work to do on a scenario's model once its concrete type and dimensions are known: the
/// way for code outside this file to be monomorphised per model without listing the models
/// again (see [`visit_model`]).
pub trait ModelVisitor {
    /// What the work produces.
    type Output;
    /// Does the work on the scenario's discrete `model`, of `NX` states and `NU` controls:
    /// a continuous model already discretised with the scenario's `dt` and `integrator`
    /// ([`Discretized`]), or a discrete equation model.
    fn visit<F, const NX: usize, const NU: usize>(self, model: F) -> Result<Self::Output, SimError>
    where
        F: StepModel<NX, NU> + Clone + Send + 'static;
}

/// Calls `visitor` with the model of `scenario` (which must be valid).
pub fn visit_model<V: ModelVisitor>(
    scenario: &Scenario,
    visitor: V,
) -> Result<V::Output, SimError> {
    with_model!(scenario, model, NX, NU => visitor.visit::<_, NX, NU>(model))
}

/// The sensors of `scenario` ([`Scenario::sensor_list`]), reading the model's planar pose.
///
/// The scenario must be valid: an equation sensor that does not compile is left out (see
/// [`try_sensors`]).
pub fn sensors(scenario: &Scenario) -> SensorSuite {
    try_sensors(scenario).unwrap_or_else(|_| {
        let mut s = scenario.clone();
        s.sensors
            .retain(|c| !matches!(c, SensorConfig::Equations(_)));
        try_sensors(&s).unwrap_or_else(|_| SensorSuite::new(Vec::new()))
    })
}

/// The sensors of `scenario`, or the error of an equation sensor that does not compile.
pub fn try_sensors(scenario: &Scenario) -> Result<SensorSuite, super::ScenarioError> {
    let info = scenario.model_info();
    let pose = info.pose;
    let position = pose.map_or([0, 1], |p| [p.x, p.y]);
    let heading = pose.and_then(|p| p.heading).unwrap_or(0);
    let list = scenario
        .sensor_list()
        .into_iter()
        .enumerate()
        .map(|(k, c)| {
            Ok(match c {
                SensorConfig::RangeBearing { landmarks, .. } => Sensor::RangeBearing(
                    RangeBearing::new(landmarks.iter().map(|l| arr(l)).collect(), position),
                ),
                SensorConfig::Position { .. } => Sensor::Position(PositionFix { position }),
                SensorConfig::Heading { .. } => Sensor::Heading(Heading { heading }),
                SensorConfig::Equations(e) => {
                    Sensor::Equations(e.compile(&info.states, &format!("sensors[{k}]"))?)
                }
            })
        })
        .collect::<Result<_, super::ScenarioError>>()?;
    Ok(SensorSuite::new(list))
}

/// The first `N` entries of `v` as an array (validation has checked the length).
fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(0.0))
}

fn bounds<const N: usize>(lower: &[f64], upper: &[f64]) -> Bounds<N> {
    Bounds::new(arr(lower), arr(upper))
}

/// The reference of `scenario` as a function of time (no allocation per call).
pub(super) fn reference<const NX: usize, const NU: usize>(
    scenario: &Scenario,
) -> impl Fn(f64) -> ([f64; NX], [f64; NU]) + Send + 'static {
    let goal: [f64; NX] = arr(&scenario.goal);
    let goal_control: [f64; NU] = arr(&scenario.goal_control);
    let line = scenario.line_reference();
    move |t| {
        let (mut x, mut u) = (goal, goal_control);
        if let Some(line) = &line {
            line.at(t, &mut x, &mut u);
        }
        (x, u)
    }
}

/// The scenario's MPC for the discrete `model` (a continuous one as
/// `Discretized::new(model, s.dt, s.integrator)`), with its reference at time 0.
pub fn mpc<F, const NX: usize, const NU: usize>(
    model: F,
    s: &Scenario,
    settings: SolverSettings,
) -> Result<TrackingMpc<F, NX, NU>, SettingsError>
where
    F: StepModel<NX, NU>,
{
    let m = &s.mpc;
    let mut ocp = TrackingOcp::new(
        model,
        m.horizon,
        arr(&s.goal),
        arr(&s.goal_control),
        arr(&m.state_weight),
        arr(&m.control_weight),
    );
    ocp.terminal_weight = arr(&m.terminal_weight);
    ocp.state_bounds = bounds(&m.state_lower, &m.state_upper);
    ocp.control_bounds = bounds(&m.control_lower, &m.control_upper);
    ocp.set_obstacles(&s.obstacle_constraints())
        .map_err(|e| SettingsError {
            field: "obstacles",
            reason: e.to_string(),
        })?;
    let r = reference::<NX, NU>(s);
    for k in 0..=m.horizon {
        let (x, u) = r(k as f64 * s.dt);
        // Stages 0..=N all exist: this cannot fail.
        let _ = ocp.set_reference_at(k, x, u);
    }
    Mpc::new(ocp, settings)
}

/// The scenario's MHE for the discrete `model` and `sensors` (whatever `estimator.kind`
/// says).
pub fn mhe<F, const NX: usize, const NU: usize>(
    model: F,
    sensors: SensorSuite,
    s: &Scenario,
    settings: SolverSettings,
) -> Result<MheEstimator<F, SensorSuite, NX, NU>, SimError>
where
    F: StepModel<NX, NU>,
{
    let e = &s.estimator;
    let start: [f64; NX] = arr(&s.start);
    let mut ocp = MheProblem::new(
        model,
        sensors,
        &s.measurement_weight(),
        arr(&s.control_noise_weight()),
    )
    .map_err(|err| SimError::Estimator(err.to_string()))?;
    ocp.state_bounds = bounds(&e.state_lower, &e.state_upper);
    ocp.control_bounds = bounds(&e.control_lower, &e.control_upper);
    let to_sim = |err: crate::ocp::ProblemDataError| SimError::Estimator(err.to_string());
    if !e.huber.is_empty() {
        ocp.set_losses(&s.measurement_losses()).map_err(to_sim)?;
    }
    let mut mhe = MovingHorizon::new(ocp, e.horizon, start, settings)?;
    let arrival = super::arrival_cost(s.arrival_kind(), start, arr(&s.prior_weight()));
    mhe.set_arrival_cost(arrival).map_err(to_sim)?;
    Ok(MheEstimator::new(mhe, e.horizon))
}

/// The scenario's estimator for the discrete `model` and `sensors`.
pub fn estimator<F, const NX: usize, const NU: usize>(
    model: F,
    sensors: SensorSuite,
    s: &Scenario,
    settings: SolverSettings,
) -> Result<Box<dyn Estimator<NX, NU> + Send>, SimError>
where
    F: StepModel<NX, NU> + Send + 'static,
{
    let e = &s.estimator;
    match e.kind {
        EstimatorKind::Mhe => Ok(Box::new(mhe(model, sensors, s, settings)?)),
        EstimatorKind::Ekf => {
            let start: [f64; NX] = arr(&s.start);
            let prior_variance: [f64; NX] = arr::<NX>(&e.prior_std).map(|v| v * v);
            let ekf = ExtendedKalman::new(
                model,
                sensors,
                start,
                prior_variance,
                arr(&s.noise.actuator_std),
                &s.sensor_std(),
            )
            .map_err(|err| SimError::Estimator(err.to_string()))?;
            Ok(Box::new(EkfEstimator::new(
                ekf,
                prior_variance,
                e.startup == Startup::Growing,
            )))
        }
    }
}

fn closed_loop<F, const NX: usize, const NU: usize>(
    model: F,
    s: &Scenario,
    settings: &LoopSettings,
) -> Result<ClosedLoop<F, SensorSuite, NX, NU>, SimError>
where
    F: StepModel<NX, NU> + Clone + Send + 'static,
{
    let sensors = try_sensors(s).map_err(|e| SimError::from(model_error(e.to_string())))?;
    Ok(ClosedLoop {
        plant: model.clone(),
        controller: mpc(model.clone(), s, settings.mpc.clone())?,
        estimator: estimator(model, sensors.clone(), s, settings.estimator.clone())?,
        sensor: sensors,
        reference: Box::new(reference::<NX, NU>(s)),
        config: LoopConfig {
            dt: s.dt,
            start: arr(&s.start),
            draws_start: !s.noise.start_std.is_empty(),
            goal: arr(&s.goal),
            goal_tolerance: s.goal_tolerance,
            max_steps: s.steps_limit(),
            known_steps: if s.estimator.startup == Startup::Seed {
                s.estimator.horizon
            } else {
                0
            },
        },
    })
}
