//! Scenarios: TOML files read with serde, validated before anything runs, and the built-in presets.
//!
//! A [`Scenario`] is everything a closed-loop run needs besides the seed: the sample time and
//! integrator, the start, the goal (or a moving reference), the MPC and estimator settings,
//! the noise, and any obstacles. All units are SI and angles are in radians; TOML's `inf` and
//! `-inf` leave a bound open.
//!
//! ```
//! use recede::scenario::{self, Scenario};
//!
//! let seed = Scenario::builtin("seed").unwrap();
//! assert_eq!(seed.steps_limit(), 400);
//! assert_eq!(seed.mpc.horizon, 30);
//! assert_eq!(&scenario::builtin_names()[..4], ["seed", "workshop", "tracking", "obstacle"]);
//!
//! // Edit a preset's text and load it back: every problem is found before anything runs.
//! let text = scenario::builtin_toml("seed").unwrap().replace("horizon = 30", "horizon = 0");
//! let err = Scenario::from_toml_str(&text).unwrap_err();
//! assert_eq!(err.to_string(), "mpc.horizon: must be at least 1, got 0");
//! ```
//!
//! The presets ([`builtin_names`]) are TOML files compiled into the library;
//! [`builtin_toml`] returns the commented text, the template to copy and edit.

mod arrival;
pub mod build;
mod components;
mod equations;
mod error;
mod presets;
mod stepper;
mod validate;

pub use arrival::{arrival_cost, ArrivalKind};
pub use build::{build, run};
pub use components::{ModelConfig, ModelInfo, SensorConfig};
pub use equations::{
    EquationModelConfig, EquationSensorConfig, PoseConfig, MAX_EQUATION_CONTROLS,
    MAX_EQUATION_STATES,
};
pub use error::ScenarioError;
pub use presets::{builtin_names, builtin_toml, DEFAULT_SCENARIO};
pub use stepper::{
    build_estimator, build_planner, EstimateStep, Plan, Planner, StepEstimator, StepInputError,
};
pub use validate::{MAX_HORIZON, MAX_STEPS};

use crate::model::Integrator;
use crate::noise::{GaussianNoise, NoiseError, NoiseSource};
use crate::ocp::CircleObstacle;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A closed-loop scenario, as read from a TOML file.
///
/// Build one with [`Scenario::from_toml_str`], [`Scenario::from_file`] or
/// [`Scenario::builtin`], which all validate; a scenario assembled or edited in code should
/// be checked with [`Scenario::validate`] before it is run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (letters, digits, `-`, `_`, `.`), used for run folders.
    pub name: String,
    /// Free text describing the scenario (default empty).
    #[serde(default)]
    pub description: String,
    /// Sample time, s.
    pub dt: f64,
    /// How the dynamics are discretised (default `euler`).
    #[serde(default)]
    pub integrator: Integrator,
    /// Time limit, s: the run stops after [`Scenario::steps_limit`] steps at most.
    pub duration: f64,
    /// The robot's model (default: the seed's unicycle, `[px, py, theta]`, `[v, omega]`).
    /// Every state vector below has one entry per model state, every control vector one
    /// per model control.
    #[serde(default, skip_serializing_if = "ModelConfig::is_default")]
    pub model: ModelConfig,
    /// Initial state of the ground truth and of the estimate.
    pub start: Vec<f64>,
    /// Goal state; with a line reference, the point the line ends at and then holds.
    pub goal: Vec<f64>,
    /// Control at the goal (default zeros).
    #[serde(default)]
    pub goal_control: Vec<f64>,
    /// The run stops when `|x_est - goal|_2 <= goal_tolerance`.
    pub goal_tolerance: f64,
    /// Robot diameter, m: for drawing, and for the obstacle clearance.
    pub robot_diameter: f64,
    /// What the MPC tracks (default: regulate to the goal).
    #[serde(default)]
    pub reference: ReferenceConfig,
    /// The controller.
    pub mpc: MpcConfig,
    /// The estimator.
    pub estimator: EstimatorConfig,
    /// Actuator and sensor noise.
    pub noise: NoiseConfig,
    /// The sensors, in output order (default: the seed's range-bearing sensor at the
    /// origin, with noise `noise.sensor_std`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sensors: Vec<SensorConfig>,
    /// Round obstacles the MPC keeps clear of (default none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Obstacle>,
}

/// Which kind of reference the MPC tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// Regulate to the fixed goal state and goal control.
    #[default]
    Goal,
    /// Move along a straight line from `from` to the goal position at `speed`, then hold the
    /// goal.
    Line,
}

/// The `[reference]` table: what the MPC tracks at each time.
///
/// With `kind = "line"`, the reference position starts at `from` at time 0 and moves toward
/// the goal position at `speed` (m/s), heading along the line, with control reference
/// `[speed, 0]`; once it reaches the goal position it holds `goal` and `goal_control`.
/// The tracking preset's `x_ref(t) = 0.5 t, y_ref = 1` until `x_ref = 12` is
/// `from = [0, 1]`, `speed = 0.5`, `goal = [12, 1, 0]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// `goal` (default) or `line`.
    #[serde(default)]
    pub kind: ReferenceKind,
    /// Line start `[px, py]` at time 0, m (line only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<Vec<f64>>,
    /// Speed along the line, m/s (line only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
}

/// The `[mpc]` table: the controller's horizon, weights and bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcConfig {
    /// Prediction horizon `N` (number of controls), at least 1.
    pub horizon: usize,
    /// Diagonal of the state weight `Q` (each `>= 0`).
    pub state_weight: Vec<f64>,
    /// Diagonal of the control weight `R` (each `> 0`).
    pub control_weight: Vec<f64>,
    /// Diagonal of the terminal weight on `X_N` (each `>= 0`; default zeros, as the seed).
    #[serde(default)]
    pub terminal_weight: Vec<f64>,
    /// State lower bounds (`-inf` for none).
    pub state_lower: Vec<f64>,
    /// State upper bounds (`inf` for none).
    pub state_upper: Vec<f64>,
    /// Control lower bounds.
    pub control_lower: Vec<f64>,
    /// Control upper bounds.
    pub control_upper: Vec<f64>,
}

/// Which estimator closes the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// Moving-horizon estimation (the seed's).
    #[default]
    Mhe,
    /// An extended Kalman filter baseline.
    Ekf,
}

/// How the MHE weights follow from the noise standard deviations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Weighting {
    /// The seed's `V = inv(sqrt(cov))`: weight `1 / std`.
    #[default]
    InverseStd,
    /// The statistically proper `V = inv(cov)`: weight `1 / std^2`.
    InverseCovariance,
}

impl Weighting {
    /// The weight of a residual with standard deviation `std`.
    pub fn weight(self, std: f64) -> f64 {
        match self {
            Weighting::InverseStd => 1.0 / std,
            Weighting::InverseCovariance => 1.0 / (std * std),
        }
    }
}

/// How the estimator starts before its window is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Startup {
    /// The seed's: the ground truth is known (noise-free measurements, the estimate is the
    /// propagated state) until the window holds `horizon + 1` measurements.
    #[default]
    Seed,
    /// Honest: a growing window from the first measurement, with a prior on the initial
    /// state of standard deviation `prior_std`.
    Growing,
}

/// The `[estimator]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// `mhe` (default) or `ekf`.
    #[serde(default)]
    pub kind: EstimatorKind,
    /// MHE window `N_MHE` (controls in the window; it holds `horizon + 1` measurements), at
    /// least 1.
    pub horizon: usize,
    /// How the noise std become weights (default `inverse_std`, the seed's).
    #[serde(default)]
    pub weighting: Weighting,
    /// Start-up before the window is full (default `seed`).
    #[serde(default)]
    pub startup: Startup,
    /// Standard deviation of the initial-state prior, for the growing start-up, the
    /// arrival cost and the EKF (each `> 0`).
    pub prior_std: Vec<f64>,
    /// The MHE's arrival cost on the window's first state: `none`, `fixed` (the seed's
    /// diagonal weight from `prior_std`), `filtering`, `kalman` or `smoothing` (a covariance
    /// propagated at every slide). Default: `fixed` with the growing start-up, `none` with the seed's
    /// (see [`Scenario::arrival_kind`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arrival: Option<ArrivalKind>,
    /// The MHE's pseudo-Huber thresholds, one per measurement output (in the order of the
    /// sensor noise channels), in units of that channel's std (each `> 0`; `inf` keeps the
    /// channel quadratic). Default empty: every channel quadratic (see
    /// [`Scenario::measurement_losses`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub huber: Vec<f64>,
    /// State lower bounds.
    pub state_lower: Vec<f64>,
    /// State upper bounds.
    pub state_upper: Vec<f64>,
    /// Control lower bounds.
    pub control_lower: Vec<f64>,
    /// Control upper bounds.
    pub control_upper: Vec<f64>,
}

/// The `[noise]` table: zero-mean Gaussian noise standard deviations (each `> 0`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseConfig {
    /// Actuator noise, one per control (`[v (m/s), omega (rad/s)]`), added to the commanded
    /// control.
    pub actuator_std: Vec<f64>,
    /// Noise `[range (m), bearing (rad)]` of the seed's sensor, for a scenario without
    /// `[[sensors]]` (each listed sensor has its own `std` instead).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_std: Option<Vec<f64>>,
    /// Per measurement output (in the order of the sensor noise channels), the probability
    /// in `[0, 1]` that a step's measurement is an outlier (default empty: none). An
    /// outlier adds a zero-mean Gaussian of std `outlier_std` to that channel's noise,
    /// drawn from streams of its own (see [`crate::noise::Outliers`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outlier_probability: Vec<f64>,
    /// Per measurement output, the std of an outlier (each `>= 0`); given exactly when
    /// `outlier_probability` is.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outlier_std: Vec<f64>,
    /// Per state, the std of the truth's first state around `start` (each `>= 0`; default
    /// empty: the truth starts exactly at `start`). The truth then starts at
    /// `start + N(0, diag(start_std^2))`, angles wrapped, drawn from streams of its own
    /// (see [`crate::noise::GaussianNoise::with_start`]) and recorded in the noise file,
    /// while the estimator still starts from `start` with its prior: the standard
    /// `x0 ~ N(x̂0, P0)` experiment when `start_std = estimator.prior_std`. The first
    /// measurement `y_0` is then noisy like every later one (with the growing start-up; the
    /// seed's start-up hands over noise-free measurements while the truth is known).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub start_std: Vec<f64>,
}

/// One `[[obstacles]]` entry: a round obstacle in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre x, m.
    pub x: f64,
    /// Centre y, m.
    pub y: f64,
    /// Diameter, m (`> 0`).
    pub diameter: f64,
}

impl Obstacle {
    /// The centre-to-centre distance a robot of `robot_diameter` must keep:
    /// `(robot_diameter + diameter) / 2`.
    pub fn clearance(&self, robot_diameter: f64) -> f64 {
        (robot_diameter + self.diameter) / 2.0
    }
}

/// A straight-line reference in the plane (see [`Scenario::reference_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineReference {
    /// Start `[px, py]` at time 0.
    pub from: [f64; 2],
    /// End `[px, py]` (the goal's position).
    pub to: [f64; 2],
    /// Speed along the line, m/s.
    pub speed: f64,
    /// Where the position and heading sit in the state.
    pub pose: crate::model::PlanarPose,
}

impl LineReference {
    /// Overwrites the goal `state` and goal `control` with the reference at time `t`, until
    /// the line reaches its end (from then on they hold).
    pub fn at(&self, t: f64, state: &mut [f64], control: &mut [f64]) {
        let (dx, dy) = (self.to[0] - self.from[0], self.to[1] - self.from[1]);
        let length = dx.hypot(dy);
        let travelled = (self.speed * t).max(0.0);
        if travelled >= length {
            return;
        }
        let (ux, uy) = (dx / length, dy / length);
        state[self.pose.x] = self.from[0] + travelled * ux;
        state[self.pose.y] = self.from[1] + travelled * uy;
        if let Some(h) = self.pose.heading {
            state[h] = dy.atan2(dx);
        }
        control.fill(0.0);
        if let Some(c) = control.first_mut() {
            *c = self.speed;
        }
    }
}

impl Scenario {
    /// Parses a scenario from TOML text and validates it.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let deserializer = toml::de::Deserializer::parse(text)?;
        let scenario: Scenario = serde_path_to_error::deserialize(deserializer).map_err(|e| {
            let field = e.path().to_string();
            let error = e.into_inner();
            // An unknown or missing field is named by the parser itself; the path then
            // points at the table ("." at the top), which adds nothing.
            if field.is_empty() || field == "." {
                ScenarioError::Parse(error)
            } else {
                ScenarioError::ParseAt { field, error }
            }
        })?;
        let mut scenario = scenario;
        scenario.fill_defaults();
        scenario.validate()?;
        Ok(scenario)
    }

    /// Fills the vectors left out of the file with their defaults, sized by the model:
    /// `goal_control` and `mpc.terminal_weight` become zeros.
    pub fn fill_defaults(&mut self) {
        let info = self.model.info();
        if self.goal_control.is_empty() {
            self.goal_control = vec![0.0; info.controls.len()];
        }
        if self.mpc.terminal_weight.is_empty() {
            self.mpc.terminal_weight = vec![0.0; info.states.len()];
        }
    }

    /// The model's names and pose.
    pub fn model_info(&self) -> ModelInfo {
        self.model.info()
    }

    /// The sensors as listed, or the seed's range-bearing sensor at the origin with noise
    /// `noise.sensor_std` when none are.
    pub fn sensor_list(&self) -> Vec<SensorConfig> {
        if self.sensors.is_empty() {
            vec![SensorConfig::RangeBearing {
                landmarks: vec![vec![0.0, 0.0]],
                std: self.noise.sensor_std.clone().unwrap_or_default(),
            }]
        } else {
            self.sensors.clone()
        }
    }

    /// The noise standard deviation of every measurement output, in output order.
    pub fn sensor_std(&self) -> Vec<f64> {
        self.sensor_list()
            .iter()
            .flat_map(SensorConfig::output_std)
            .collect()
    }

    /// Reads, parses and validates the scenario file at `path`; errors name the file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Scenario::from_toml_str(&text).map_err(|error| ScenarioError::InFile {
            path: path.to_path_buf(),
            error: Box::new(error),
        })
    }

    /// The built-in scenario `name` (one of [`builtin_names`]).
    pub fn builtin(name: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_str(builtin_toml(name)?)
    }

    /// The scenario as TOML (without comments) that [`Scenario::from_toml_str`] reads back
    /// to an equal scenario, every number bit for bit.
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        Ok(toml::to_string(self)?)
    }

    /// Checks every rule a scenario must satisfy before it runs; the error names the first
    /// offending field by its TOML path.
    ///
    /// The rules: `dt`, `duration`, `goal_tolerance`, `robot_diameter`, control weights,
    /// noise and prior standard deviations and obstacle diameters are positive; state and
    /// terminal weights are not negative, and some state or terminal weight is positive;
    /// horizons are between 1 and [`MAX_HORIZON`]; `duration / dt` gives between 1 and
    /// [`MAX_STEPS`] steps; no number is NaN and only bounds may be infinite; every lower
    /// bound is below its upper bound; the start and the goal lie within the MPC and the
    /// estimator state bounds (the heading wrapped to (-pi, pi] for the estimator), and the
    /// goal control within the MPC control bounds; a line reference has a `from` inside the
    /// MPC bounds and distinct from the goal, and a `speed` the MPC can command; neither the
    /// start nor the goal overlaps an obstacle; `estimator.huber`, `noise.outlier_probability`
    /// and `noise.outlier_std` have one entry per measurement output, the Huber thresholds
    /// positive (`inf` allowed), the probabilities in `[0, 1]` and the outlier std not
    /// negative, the last two given together.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        validate::validate(self)
    }

    /// The most steps a run takes: `duration / dt`, rounded to the nearest integer.
    pub fn steps_limit(&self) -> usize {
        let steps = (self.duration / self.dt).round();
        if steps.is_finite() && steps > 0.0 {
            // Saturating conversion; validation keeps it at most MAX_STEPS.
            steps as usize
        } else {
            0
        }
    }

    /// The state and control reference `(x_ref, u_ref)` at absolute time `t` (seconds from
    /// the start of the run).
    ///
    /// For `kind = "goal"` this is `(goal, goal_control)` at every time. For `kind = "line"`
    /// the reference moves from `from` toward the goal position at `speed` with heading
    /// along the line and `u_ref = [speed, 0]`, and holds `(goal, goal_control)` from the
    /// time it reaches the goal position on (before time 0 it waits at `from`).
    ///
    /// The line runs in the model's planar position (its heading, if any, along the line);
    /// the other states hold their goal values, the first control is the speed and the
    /// others are zero.
    pub fn reference_at(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        let mut state = self.goal.clone();
        let mut control = self.goal_control.clone();
        if let Some(line) = self.line_reference() {
            line.at(t, &mut state, &mut control);
        }
        (state, control)
    }

    /// The line reference, when `reference.kind = "line"` (see [`Scenario::reference_at`]).
    pub fn line_reference(&self) -> Option<LineReference> {
        let (ReferenceKind::Line, Some(from), Some(speed), Some(pose)) = (
            self.reference.kind,
            self.reference.from.as_deref(),
            self.reference.speed,
            self.model.info().pose,
        ) else {
            return None;
        };
        Some(LineReference {
            from: [from[0], from[1]],
            to: [self.goal[pose.x], self.goal[pose.y]],
            speed,
            pose,
        })
    }

    /// The diagonal of the MHE measurement weight `V`, one entry per measurement output,
    /// from the sensors' noise std ([`Scenario::sensor_std`]) by the estimator's
    /// [`Weighting`].
    pub fn measurement_weight(&self) -> Vec<f64> {
        let w = self.estimator.weighting;
        self.sensor_std().iter().map(|&s| w.weight(s)).collect()
    }

    /// The diagonal of the MHE control weight `W`, from `noise.actuator_std` by the
    /// estimator's [`Weighting`].
    pub fn control_noise_weight(&self) -> Vec<f64> {
        let w = self.estimator.weighting;
        self.noise
            .actuator_std
            .iter()
            .map(|&s| w.weight(s))
            .collect()
    }

    /// The diagonal of the initial-state prior weight `P` (growing start-up, arrival cost),
    /// from `estimator.prior_std` by the estimator's [`Weighting`].
    pub fn prior_weight(&self) -> Vec<f64> {
        let w = self.estimator.weighting;
        self.estimator
            .prior_std
            .iter()
            .map(|&s| w.weight(s))
            .collect()
    }

    /// The obstacles as MPC path constraints, each with clearance
    /// `(robot_diameter + diameter) / 2`.
    pub fn obstacle_constraints(&self) -> Vec<CircleObstacle> {
        self.obstacles
            .iter()
            .map(|o| CircleObstacle {
                x: o.x,
                y: o.y,
                clearance: o.clearance(self.robot_diameter),
            })
            .collect()
    }

    /// Seeded Gaussian noise with this scenario's standard deviations, its sensor
    /// outliers (`noise.outlier_probability`, `noise.outlier_std`) if any, and the draw of
    /// the truth's start (`noise.start_std`) if any.
    pub fn noise_source(&self, seed: u64) -> Result<NoiseSource, NoiseError> {
        let mut g = GaussianNoise::new(&self.noise.actuator_std, &self.sensor_std(), seed)?;
        if !self.noise.outlier_probability.is_empty() {
            g = g.with_outliers(&self.noise.outlier_probability, &self.noise.outlier_std)?;
        }
        if !self.noise.start_std.is_empty() {
            g = g.with_start(&self.noise.start_std)?;
        }
        Ok(NoiseSource::Gaussian(g))
    }
}

#[cfg(test)]
mod tests;
