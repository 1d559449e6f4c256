//! The `[model]` and `[[sensors]]` tables: which robot, and what it measures.
//!
//! A scenario without them is the seed's: the unicycle, and one range-bearing sensor at the
//! origin whose noise is `noise.sensor_std`.

use super::equations::{EquationModelConfig, EquationSensorConfig};
use crate::model::{Bicycle, Dynamics, PlanarPose, Unicycle, UnicycleDynamic};
use serde::{Deserialize, Serialize};

/// The `[model]` table: the robot's dynamics and their parameters.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ModelConfig {
    /// The seed's unicycle: states `[px, py, theta]`, controls `[v, omega]`.
    #[default]
    Unicycle,
    /// A kinematic car: states `[px, py, theta, delta]`, controls `[v, delta_rate]`.
    Bicycle {
        /// Distance between the axles, m (`> 0`).
        wheelbase: f64,
    },
    /// A differential drive at acceleration level: states `[px, py, theta, v, omega]`,
    /// controls `[a, alpha]`.
    UnicycleDynamic,
    /// A model written as equations (see [`EquationModelConfig`]).
    Equations(Box<EquationModelConfig>),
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

    /// The model's names and pose.
    pub fn info(&self) -> ModelInfo {
        match self {
            ModelConfig::Unicycle => info_of("unicycle", &Unicycle),
            ModelConfig::Bicycle { wheelbase } => info_of("bicycle", &Bicycle::new(*wheelbase)),
            ModelConfig::UnicycleDynamic => info_of("unicycle_dynamic", &UnicycleDynamic),
            ModelConfig::Equations(e) => e.info(),
        }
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
