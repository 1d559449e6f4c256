//! The `[model]` and `[[sensors]]` tables: which robot, and what it measures.
//!
//! A scenario without them is the seed's: the unicycle, and one range-bearing sensor at the
//! origin whose noise is `noise.sensor_std`.

use super::equations::{EquationModelConfig, EquationSensorConfig};
use super::ScenarioError;
use crate::model::{builtin_models, Dynamics, PlanarPose};
use serde::{Deserialize, Serialize};

/// Folds the entries of `builtin_models!` (in `model/mod.rs`) into the variants of
/// [`ModelConfig`]: a unit variant for a model without parameters, a struct variant with one
/// `f64` per parameter otherwise; then defines the enum with the equation model last.
macro_rules! model_config {
    (() $($entries:tt)*) => {
        model_config!(@fold [] $($entries)*);
    };
    (@fold [$($done:tt)*] $(#[$doc:meta])* $file:ident::$ty:ident = $kind:literal
        [$nx:literal, $nu:literal] {} $(, $($rest:tt)*)?) => {
        model_config!(@fold [$($done)* $(#[$doc])* #[serde(rename = $kind)] $ty,] $($($rest)*)?);
    };
    (@fold [$($done:tt)*] $(#[$doc:meta])* $file:ident::$ty:ident = $kind:literal
        [$nx:literal, $nu:literal] { $($(#[$pdoc:meta])* $p:ident),+ } $(, $($rest:tt)*)?) => {
        model_config!(@fold [$($done)* $(#[$doc])* #[serde(rename = $kind)]
            $ty { $($(#[$pdoc])* $p: f64),+ },] $($($rest)*)?);
    };
    (@fold [$($done:tt)*]) => {
        /// The `[model]` table: the robot's dynamics and their parameters (the built-in
        /// models are listed once, in `model/mod.rs`).
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
        pub enum ModelConfig {
            $($done)*
            /// A model written as equations (see [`EquationModelConfig`]).
            Equations(Box<EquationModelConfig>),
        }
    };
}
builtin_models!(model_config!());

/// The built-in model `$ty` from the values of its parameters `$p` (bound by a
/// `ModelConfig::$ty { .. }` pattern): `Default` without parameters.
macro_rules! new_model {
    ($ty:ident []) => {
        <crate::model::$ty as Default>::default()
    };
    ($ty:ident [$($p:ident),+]) => {
        <crate::model::$ty as crate::model::FromParameters>::from_parameters(&[$(*$p),+])
    };
}
pub(super) use new_model;

/// The checks of a built-in model's parameters: `Err((index, reason))`.
macro_rules! check_params {
    ($ty:ident []) => {
        Ok::<(), (usize, String)>(())
    };
    ($ty:ident [$($p:ident),+]) => {
        <crate::model::$ty as crate::model::FromParameters>::check_parameters(&[$(*$p),+])
    };
}

/// `ModelConfig::info` and `ModelConfig::check_builtin` over the entries.
macro_rules! model_config_impl {
    (() $($(#[$doc:meta])* $file:ident::$ty:ident = $kind:literal [$nx:literal, $nu:literal]
        { $($(#[$pdoc:meta])* $p:ident),* }),* $(,)?) => {
        impl ModelConfig {
            /// The model's names and pose.
            pub fn info(&self) -> ModelInfo {
                match self {
                    $(ModelConfig::$ty { $($p),* } => {
                        info_of::<_, $nx, $nu>($kind, &new_model!($ty [$($p),*]))
                    })*
                    ModelConfig::Equations(e) => e.info(),
                }
            }

            /// Checks a built-in model's parameters; the error names the field
            /// (`model.wheelbase`). Equation models are checked by their own rules.
            pub(super) fn check_builtin(&self) -> Result<(), ScenarioError> {
                match self {
                    $(ModelConfig::$ty { $($p),* } => check_params!($ty [$($p),*]).map_err(
                        |(i, reason)| {
                            let names: &[&str] = &[$(stringify!($p)),*];
                            ScenarioError::invalid(format!("model.{}", names[i]), reason)
                        },
                    ),)*
                    ModelConfig::Equations(_) => Ok(()),
                }
            }
        }
    };
}
builtin_models!(model_config_impl!());

impl Default for ModelConfig {
    /// The seed's unicycle.
    fn default() -> Self {
        ModelConfig::Unicycle
    }
}

/// What validation and the figures need to know about a model: its names and pose.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// The model's name in the TOML (`unicycle`).
    pub kind: &'static str,
    /// The states' names.
    pub states: Vec<String>,
    /// Which states are angles.
    pub angle_states: Vec<bool>,
    /// The controls' names.
    pub controls: Vec<String>,
    /// Where the planar pose sits in the state.
    pub pose: Option<PlanarPose>,
}

fn info_of<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
    kind: &'static str,
    m: &M,
) -> ModelInfo {
    ModelInfo {
        kind,
        states: m.state_names(),
        angle_states: m.angle_states().to_vec(),
        controls: m.control_names(),
        pose: m.planar_pose(),
    }
}

impl ModelConfig {
    /// Whether this is the default (the unicycle), which is not written out.
    pub fn is_default(&self) -> bool {
        *self == ModelConfig::default()
    }
}

/// One `[[sensors]]` entry. Each sensor reads the model's planar pose; `std` is its noise
/// standard deviation (each `> 0`), which also sets the estimator's weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SensorConfig {
    /// Range and bearing to each landmark: outputs `range`, `bearing` (one landmark) or
    /// `range_<l>`, `bearing_<l>`.
    RangeBearing {
        /// Landmark positions `[x, y]`, m (default: one at the origin).
        #[serde(default = "origin")]
        landmarks: Vec<Vec<f64>>,
        /// Noise `[range (m), bearing (rad)]`, the same for every landmark.
        std: Vec<f64>,
    },
    /// A position fix: outputs `pos_x`, `pos_y`.
    Position {
        /// Noise `[x (m), y (m)]`.
        std: Vec<f64>,
    },
    /// A heading (compass, IMU yaw), wrapped: output `heading`.
    Heading {
        /// Noise, rad.
        std: f64,
    },
    /// Outputs written as equations of the model's states (see [`EquationSensorConfig`]).
    Equations(EquationSensorConfig),
}

fn origin() -> Vec<Vec<f64>> {
    vec![vec![0.0, 0.0]]
}

impl SensorConfig {
    /// The TOML name of the kind.
    pub fn kind(&self) -> &'static str {
        match self {
            SensorConfig::RangeBearing { .. } => "range_bearing",
            SensorConfig::Position { .. } => "position",
            SensorConfig::Heading { .. } => "heading",
            SensorConfig::Equations(_) => "equations",
        }
    }

    /// The noise standard deviation of each output, in output order.
    pub fn output_std(&self) -> Vec<f64> {
        match self {
            SensorConfig::RangeBearing { landmarks, std } => {
                landmarks.iter().flat_map(|_| std.iter().copied()).collect()
            }
            SensorConfig::Position { std } => std.clone(),
            SensorConfig::Heading { std } => vec![*std],
            SensorConfig::Equations(e) => e.std.clone(),
        }
    }
}
