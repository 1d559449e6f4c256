//! `[model] kind = "equations"` and `[[sensors]] kind = "equations"`: a model or a sensor
//! written as equations in the scenario file, compiled once into a tape
//! ([`crate::model::equations`]).
//!
//! The model's dimensions are compile-time constants below the loop, so building
//! dispatches them once to a loop monomorphised for them, over a bounded table:
//! [`MAX_EQUATION_STATES`] states and [`MAX_EQUATION_CONTROLS`] controls at most.

use super::{ModelInfo, ScenarioError};
use crate::model::equations::{
    EquationError, EquationModel, EquationModelSpec, EquationOutputSpec, EquationOutputs,
    Equations, PoseSpec,
};
use crate::model::{Integrator, PlanarPose};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The most states an equation model may declare (the size of the dispatch table).
pub const MAX_EQUATION_STATES: usize = 8;

/// The most controls an equation model may declare (the size of the dispatch table).
pub const MAX_EQUATION_CONTROLS: usize = 4;

/// The `[model]` table of `kind = "equations"`: continuous dynamics (`rhs`, integrated by
/// the scenario's `integrator` over each sample `dt`) or a discrete map (`next`, the state
/// after one sample as it is), one equation per state; exactly one of the two.
///
/// ```toml
/// [model]
/// kind = "equations"
/// states = ["px", "py", "theta"]
/// controls = ["v", "omega"]
/// rhs = ["v*cos(theta)", "v*sin(theta)", "omega"]
/// angles = ["theta"]
/// pose = { x = "px", y = "py", heading = "theta" }
/// ```
///
/// The same robot as a discrete map (Euler over `T = 0.1` s, `T` a parameter that should
/// equal the scenario's `dt`: the map does not read `dt`):
///
/// ```toml
/// [model]
/// kind = "equations"
/// states = ["px", "py", "theta"]
/// controls = ["v", "omega"]
/// parameters = { T = 0.1 }
/// next = ["px + T*v*cos(theta)", "py + T*v*sin(theta)", "theta + T*omega"]
/// angles = ["theta"]
/// ```
///
/// A discrete model is not integrated, so the scenario's `integrator` does not apply: the
/// default `euler` is accepted and unused, `rk4` is refused (it would say the map is
/// integrated when it is not).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EquationModelConfig {
    /// State names, in state order.
    pub states: Vec<String>,
    /// Control names, in control order.
    pub controls: Vec<String>,
    /// Parameters by name (fixed numbers, folded into the tape).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub parameters: BTreeMap<String, f64>,
    /// The continuous right-hand side, one equation per state, integrated by the
    /// scenario's integrator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rhs: Option<Vec<String>>,
    /// A discrete map over one sample, one next-state expression per state (instead of
    /// `rhs`; the scenario's `integrator` does not apply).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next: Option<Vec<String>>,
    /// The states that are angles (their errors are wrapped).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub angles: Vec<String>,
    /// The planar pose by state names (for sensors that read it, obstacles and figures).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseConfig>,
}

/// `pose = { x = "px", y = "py", heading = "theta" }`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// The x coordinate's state.
    pub x: String,
    /// The y coordinate's state.
    pub y: String,
    /// The heading's state, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<String>,
}

/// The fields of a `[[sensors]] kind = "equations"` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EquationSensorConfig {
    /// One expression of the model's states (and `parameters`) per output.
    pub outputs: Vec<String>,
    /// Output names (default `y0`, `y1`, ...), used for record columns.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub names: Vec<String>,
    /// One flag per output: whether it is an angle (default: none is).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub angles: Vec<bool>,
    /// Parameters by name (landmark positions, offsets, ...).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub parameters: BTreeMap<String, f64>,
    /// Noise standard deviation of each output (each `> 0`).
    pub std: Vec<f64>,
}

fn parameters(p: &BTreeMap<String, f64>) -> Vec<(String, f64)> {
    p.iter().map(|(k, v)| (k.clone(), *v)).collect()
}

/// An equation error as a scenario error under the TOML table `prefix` (`model`,
/// `sensors[1]`).
pub(super) fn equation_error(prefix: &str, error: EquationError) -> ScenarioError {
    ScenarioError::Equations {
        prefix: prefix.to_string(),
        error: Box::new(error),
    }
}

impl EquationModelConfig {
    /// The spec the equations module compiles.
    pub fn spec(&self) -> EquationModelSpec {
        let equations = match (&self.rhs, &self.next) {
            (_, Some(next)) => Equations::Next(next.clone()),
            (Some(rhs), None) => Equations::Rhs(rhs.clone()),
            (None, None) => Equations::Rhs(Vec::new()),
        };
        EquationModelSpec {
            states: self.states.clone(),
            controls: self.controls.clone(),
            parameters: parameters(&self.parameters),
            equations,
            angles: self.angles.clone(),
            pose: self.pose.as_ref().map(|p| PoseSpec {
                x: p.x.clone(),
                y: p.y.clone(),
                heading: p.heading.clone(),
            }),
        }
    }

    /// Checks the table and compiles the model; errors name the TOML field, the equation
    /// and the column.
    pub fn compile(&self) -> Result<EquationModel, ScenarioError> {
        let fail = |field: &str, reason: String| Err(ScenarioError::invalid(field, reason));
        match (&self.rhs, &self.next) {
            (None, None) => {
                return fail(
                    "model.rhs",
                    "missing: an equation model needs rhs = [...], one equation per state".into(),
                )
            }
            (Some(_), Some(_)) => {
                return fail(
                    "model.next",
                    "give either rhs (continuous) or next (discrete), not both".into(),
                )
            }
            _ => {}
        }
        if self.states.is_empty() || self.states.len() > MAX_EQUATION_STATES {
            return fail(
                "model.states",
                format!(
                    "an equation model has 1 to {MAX_EQUATION_STATES} states, got {}",
                    self.states.len()
                ),
            );
        }
        if self.controls.is_empty() || self.controls.len() > MAX_EQUATION_CONTROLS {
            return fail(
                "model.controls",
                format!(
                    "an equation model has 1 to {MAX_EQUATION_CONTROLS} controls, got {}",
                    self.controls.len()
                ),
            );
        }
        EquationModel::new(&self.spec()).map_err(|e| equation_error("model", e))
    }

    /// The names and pose, read from the table itself (unknown names give no pose).
    pub fn info(&self) -> ModelInfo {
        let index = |n: &str| self.states.iter().position(|s| s == n);
        let pose = self.pose.as_ref().and_then(|p| {
            Some(PlanarPose {
                x: index(&p.x)?,
                y: index(&p.y)?,
                heading: match &p.heading {
                    Some(h) => Some(index(h)?),
                    None => None,
                },
            })
        });
        ModelInfo {
            kind: "equations",
            states: self.states.clone(),
            angle_states: self
                .states
                .iter()
                .map(|s| self.angles.contains(s))
                .collect(),
            controls: self.controls.clone(),
            pose,
        }
    }
}

impl EquationSensorConfig {
    /// Compiles the outputs over the model's `states`; errors are under `prefix`
    /// (`sensors[1]`).
    pub fn compile(
        &self,
        states: &[String],
        prefix: &str,
    ) -> Result<EquationOutputs, ScenarioError> {
        let angles = if self.angles.is_empty() {
            vec![false; self.outputs.len()]
        } else {
            self.angles.clone()
        };
        if self.outputs.is_empty() {
            return Err(ScenarioError::invalid(
                format!("{prefix}.outputs"),
                "needs at least one output equation",
            ));
        }
        let spec = EquationOutputSpec {
            states: states.to_vec(),
            parameters: parameters(&self.parameters),
            outputs: self.outputs.clone(),
            names: self.names.clone(),
            angles,
        };
        EquationOutputs::new(&spec).map_err(|e| equation_error(prefix, e))
    }
}

/// Calls `$body` with the consts `$nx` and `$nu` set to the run-time `($n, $m)`, for every
/// pair of the table (states 1 to 8, controls 1 to 4); `$other` otherwise.
macro_rules! with_dims {
    ($n:expr, $m:expr, $nx:ident, $nu:ident, $other:expr => $body:expr) => {
        with_dims!(@rows ($n, $m), $nx, $nu, $other, $body; 1 2 3 4 5 6 7 8)
    };
    (@rows $dims:expr, $nx:ident, $nu:ident, $other:expr, $body:expr; $($i:literal)*) => {
        match $dims {
            $(
                ($i, 1) => { const $nx: usize = $i; const $nu: usize = 1; $body }
                ($i, 2) => { const $nx: usize = $i; const $nu: usize = 2; $body }
                ($i, 3) => { const $nx: usize = $i; const $nu: usize = 3; $body }
                ($i, 4) => { const $nx: usize = $i; const $nu: usize = 4; $body }
            )*
            _ => $other,
        }
    };
}
pub(super) use with_dims;

/// The `[model]` table's own rules: a built-in model's parameter checks (the bicycle's
/// positive wheelbase), equations that compile, and no integrator other than the default
/// for a discrete (`next`) model, which is not integrated.
pub(super) fn check_model(
    model: &super::ModelConfig,
    integrator: Integrator,
) -> Result<(), ScenarioError> {
    match model {
        super::ModelConfig::Equations(e) => {
            let compiled = e.compile()?;
            if compiled.is_discrete() && integrator != Integrator::default() {
                let name = match integrator {
                    Integrator::Euler => "euler",
                    Integrator::Rk4 => "rk4",
                };
                return Err(ScenarioError::invalid(
                    "integrator",
                    format!(
                        "is \"{name}\" but the model is discrete (model.next is the state \
                         after one sample, not integrated): remove integrator, or write \
                         model.rhs to integrate continuous dynamics"
                    ),
                ));
            }
            Ok(())
        }
        builtin => builtin.check_builtin(),
    }
}

/// An equation sensor's rules: its outputs compile over the model's states, and it has one
/// positive `std` per output.
pub(super) fn check_sensor(
    e: &EquationSensorConfig,
    info: &ModelInfo,
    base: &str,
) -> Result<(), ScenarioError> {
    let outputs = e.compile(&info.states, base)?;
    let field = format!("{base}.std");
    let n = outputs.num_outputs();
    if e.std.len() != n {
        return Err(ScenarioError::invalid(
            field,
            format!("has {} entries, expected {n} (one per output)", e.std.len()),
        ));
    }
    for (i, &v) in e.std.iter().enumerate() {
        if !(v.is_finite() && v > 0.0) {
            return Err(ScenarioError::invalid(
                format!("{field}[{i}]"),
                format!("must be positive, got {v}"),
            ));
        }
    }
    Ok(())
}
