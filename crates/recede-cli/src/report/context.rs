//! [`ReportContext`]: what the report needs to know about the scenario and the run's
//! vectors, beyond the records themselves.

use recede::model::PlanarPose;
use recede::sim::record::RecordNames;

/// A round obstacle in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre x, m.
    pub x: f64,
    /// Centre y, m.
    pub y: f64,
    /// Diameter, m.
    pub diameter: f64,
}

/// How the path figure and the animation draw the robot's body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobotShape {
    /// A disc of the robot's diameter with a heading mark (the unicycle).
    Unicycle,
    /// A car: a body around the rear axle, `wheelbase` long, with front wheels turned by the
    /// steering-angle state at index `steer` (straight when `None`).
    Car {
        /// Distance between the axles, m.
        wheelbase: f64,
        /// Index of the steering-angle state, if the model has one.
        steer: Option<usize>,
    },
}

/// How a state's value follows from one measurement alone (drawn as dots on its panel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FromMeasurement {
    /// Component `axis` (0: x, 1: y) of `landmark + range * (cos bearing, sin bearing)`,
    /// from the outputs at indices `range` and `bearing`.
    RangeBearing {
        /// Index of the range output.
        range: usize,
        /// Index of the bearing output.
        bearing: usize,
        /// The landmark's position, m.
        landmark: [f64; 2],
        /// 0 for x, 1 for y.
        axis: usize,
    },
    /// The output at this index measures the state directly (a position fix, a heading).
    Output(usize),
}

impl FromMeasurement {
    /// The state's value from the measurement `y` (NaN where `y` is too short).
    pub fn value(&self, y: &[f64]) -> f64 {
        match *self {
            FromMeasurement::RangeBearing {
                range,
                bearing,
                landmark,
                axis,
            } => match (y.get(range), y.get(bearing)) {
                (Some(&r), Some(&b)) if axis == 0 => landmark[0] + r * b.cos(),
                (Some(&r), Some(&b)) => landmark[1] + r * b.sin(),
                _ => f64::NAN,
            },
            FromMeasurement::Output(i) => y.get(i).copied().unwrap_or(f64::NAN),
        }
    }
}

/// What the report needs to know about the scenario, beyond the run's records.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportContext {
    /// The scenario's name (titles and the page heading).
    pub scenario_name: String,
    /// Sample time, s (time axes and the animation's frame delay).
    pub dt: f64,
    /// The names of the record's vectors (states, controls, outputs) and the estimator that
    /// ran, which label every panel.
    pub names: RecordNames,
    /// Which outputs are angles (their lines break where they wrap); missing entries are
    /// not angles.
    pub angle_outputs: Vec<bool>,
    /// One line naming the sensors, for the sensor figure's title (`Range-bearing sensor at
    /// the origin`).
    pub sensor_title: String,
    /// For each state, how one measurement alone gives it (`None`: no sensor inverts it).
    pub from_measurement: Vec<Option<FromMeasurement>>,
    /// Where the planar position and heading sit in the state; `None` for a model without
    /// one (no path figure, no animation).
    pub pose: Option<PlanarPose>,
    /// How to draw the robot's body.
    pub shape: RobotShape,
    /// Goal pose `[px, py, heading]` in the plane (NaN where the model has none; for
    /// tracking: the end of the reference).
    pub goal: [f64; 3],
    /// Robot diameter, m (the body's width; 0 draws a default-sized marker).
    pub robot_diameter: f64,
    /// The landmarks `[x, y]` the sensors measure (drawn in the plane).
    pub landmarks: Vec<[f64; 2]>,
    /// Round obstacles (empty when the scenario has none).
    pub obstacles: Vec<Obstacle>,
    /// The tracking reference `[x, y]` points to draw in the plane (empty unless tracking).
    pub reference_path: Vec<[f64; 2]>,
    /// Control lower bounds, one per control (missing or infinite: unbounded).
    pub control_lower: Vec<f64>,
    /// Control upper bounds, one per control.
    pub control_upper: Vec<f64>,
    /// The scenario TOML that produced the run, shown verbatim on the page.
    pub scenario_toml: String,
    /// Extra rows for the page's summary table, shown before the rows the page derives from
    /// the [`RunSummary`](recede::sim::record::RunSummary) itself (e.g. seed, integrator).
    pub summary_rows: Vec<(String, String)>,
}

impl ReportContext {
    /// The estimator's name for labels: `MHE`, `EKF`, ... (from [`RecordNames::estimator`]).
    pub fn estimator_label(&self) -> String {
        estimator_label(&self.names.estimator)
    }

    /// The planar pose `[x, y, heading]` of a state (heading NaN when the model has none;
    /// all NaN without a planar pose or for a short vector).
    pub fn planar(&self, state: &[f64]) -> [f64; 3] {
        let get = |i: usize| state.get(i).copied().unwrap_or(f64::NAN);
        match self.pose {
            Some(p) => [get(p.x), get(p.y), p.heading.map_or(f64::NAN, get)],
            None => [f64::NAN; 3],
        }
    }

    /// The planar position `(x, y)` of a state.
    pub fn xy(&self, state: &[f64]) -> (f64, f64) {
        let p = self.planar(state);
        (p[0], p[1])
    }

    /// Whether state `i` is an angle.
    pub fn angle_state(&self, i: usize) -> bool {
        self.names.angle_states.get(i) == Some(&true)
    }

    /// Whether output `i` is an angle.
    pub fn angle_output(&self, i: usize) -> bool {
        self.angle_outputs.get(i) == Some(&true)
    }
}

/// `mhe` -> `MHE`, `ekf` -> `EKF`; an empty name is `estimator`.
pub fn estimator_label(name: &str) -> String {
    if name.is_empty() {
        "estimator".to_string()
    } else {
        name.to_uppercase()
    }
}
