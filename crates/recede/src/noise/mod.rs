//! Actuator and sensor noise: seeded ChaCha streams, or a recorded sequence replayed from CSV.
//!
//! Every step of a closed-loop run draws one [`StepNoise`]: one actuator value per control,
//! added to the commanded control, and one sensor value per measurement output, added to
//! the measurement. The channels are named ([`NoiseChannels`]): `d<control>` for the
//! actuators and the sensors' noise names (the seed's: `dv`, `domega`, `dr`, `dalpha`).
//! A [`NoiseSource`] produces them, either
//!
//! - [`NoiseSource::Gaussian`]: zero-mean Gaussian noise from independent ChaCha8 streams
//!   (one per channel) derived from one `u64` seed. The draw of step `k` is a pure function
//!   of `(seed, channel, k)`: a run is reproducible bit for bit whatever order the steps are
//!   sampled in, and the channels never share random numbers. Sensor channels may add
//!   outliers ([`Outliers`]: a probability and a std per channel) drawn from streams of
//!   their own, so that every other draw stays as it is, and the truth's first state may be
//!   drawn around the scenario's start ([`GaussianNoise::with_start`]), again from streams
//!   of its own, recorded in [`StepNoise::start`] of step 0, together with the sensor noise
//!   of the first measurement `y_0` ([`StepNoise::start_sensor`]), which a run with a
//!   drawn start hands the estimator noisy like every later one; or
//! - [`NoiseSource::Replay`]: a recorded sequence, typically read from a CSV file with the
//!   header `step,<channels>` ([`NoiseChannels::header`]) by [`read_csv`] and written by
//!   [`write_csv`] / [`write_csv_file`] so that it reads back bit-exactly.
//!
//! ```
//! use recede::noise::{self, NoiseChannels, NoiseSource, StepNoise};
//!
//! let mut a = NoiseSource::gaussian(&[0.001, 0.026], &[0.001, 0.026], 7).unwrap();
//! let mut b = NoiseSource::gaussian(&[0.001, 0.026], &[0.001, 0.026], 7).unwrap();
//! assert_eq!(a.sample(3).unwrap(), b.sample(3).unwrap());
//!
//! let channels = NoiseChannels::seed();
//! let recorded: Vec<StepNoise> = (0..4).map(|k| a.sample(k).unwrap()).collect();
//! let csv = noise::to_csv_string(&channels, &recorded);
//! assert!(csv.starts_with("step,dv,domega,dr,dalpha\n"));
//! let mut replay = NoiseSource::Replay(noise::parse_csv(&csv, &channels).unwrap());
//! assert_eq!(replay.sample(2).unwrap(), recorded[2]);
//! assert!(replay.sample(4).is_err()); // the recording has no step 4
//! ```

mod codec;
mod gaussian;
#[cfg(test)]
mod outlier_tests;
mod outliers;
#[cfg(test)]
mod start_tests;
#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests;

pub use codec::{parse_csv, read_csv, to_csv_string, write_csv, write_csv_file};
pub use gaussian::{
    GaussianNoise, START_OUTLIER_STREAM_BASE, START_SENSOR_STREAM_BASE, START_STREAM_BASE,
};
pub use outliers::{Outliers, OUTLIER_STREAM_BASE};

use std::path::{Path, PathBuf};

/// The noise of one step of a run.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct StepNoise {
    /// Actuator noise, one value per control, added to the commanded control.
    pub actuator: Vec<f64>,
    /// Sensor noise, one value per measurement output, added to the measurement.
    pub sensor: Vec<f64>,
    /// The draw of the truth's first state around the scenario's `start`, one value per
    /// state (`noise.start_std`): filled on step 0 only, and only when the start is drawn;
    /// empty otherwise (the truth starts at `start`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub start: Vec<f64>,
    /// The sensor noise of the first measurement `y_0`, the one the estimator starts from,
    /// one value per measurement output (outliers included): filled on step 0 only, and only
    /// when the start is drawn; empty otherwise (`y_0` is noise-free). [`StepNoise::sensor`]
    /// of step `k` is the noise of `y_{k+1}`, the measurement after step `k`'s control.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub start_sensor: Vec<f64>,
}

impl StepNoise {
    /// No noise on `actuators` actuator and `sensors` sensor channels.
    pub fn zero(actuators: usize, sensors: usize) -> Self {
        Self {
            actuator: vec![0.0; actuators],
            sensor: vec![0.0; sensors],
            start: Vec::new(),
            start_sensor: Vec::new(),
        }
    }
}

/// The names of a run's noise channels: the noise CSV columns after `step`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NoiseChannels {
    /// One name per control (`d<control>`).
    pub actuator: Vec<String>,
    /// One name per measurement output (the sensors' noise names).
    pub sensor: Vec<String>,
    /// `start_<state>` for every state when the run draws its start (`noise.start_std`),
    /// empty otherwise. These columns come after the sensor channels and hold a value on
    /// step 0's row only.
    pub start: Vec<String>,
    /// `y0_<sensor channel>` for every sensor channel when the run draws its start: the
    /// noise of the first measurement, the last columns, step 0's row only; empty otherwise.
    pub start_sensor: Vec<String>,
}

impl NoiseChannels {
    /// The seed's channels: `dv`, `domega` (unicycle) and `dr`, `dalpha` (range-bearing).
    pub fn seed() -> Self {
        Self {
            actuator: vec!["dv".into(), "domega".into()],
            sensor: vec!["dr".into(), "dalpha".into()],
            start: Vec::new(),
            start_sensor: Vec::new(),
        }
    }

    /// Channels `d<control>` for `controls`, and `sensor` as given.
    pub fn new(controls: &[String], sensor: Vec<String>) -> Self {
        Self {
            actuator: controls.iter().map(|c| format!("d{c}")).collect(),
            sensor,
            start: Vec::new(),
            start_sensor: Vec::new(),
        }
    }

    /// The same channels with the start columns of a run that draws its truth's first
    /// state: `start_<state>` for the draw, then `y0_<sensor channel>` for the noise of the
    /// first measurement.
    pub fn with_start(mut self, states: &[String]) -> Self {
        self.start = states.iter().map(|s| format!("start_{s}")).collect();
        self.start_sensor = self.sensor.iter().map(|s| format!("y0_{s}")).collect();
        self
    }

    /// Every CSV column: `step`, then the actuator and the sensor channels, then the start
    /// columns (if any).
    pub fn columns(&self) -> Vec<&str> {
        std::iter::once("step")
            .chain(self.actuator.iter().map(String::as_str))
            .chain(self.sensor.iter().map(String::as_str))
            .chain(self.start.iter().map(String::as_str))
            .chain(self.start_sensor.iter().map(String::as_str))
            .collect()
    }

    /// The exact header line of the noise CSV file (`step,dv,domega,dr,dalpha` for the
    /// seed).
    pub fn header(&self) -> String {
        self.columns().join(",")
    }
}

/// What can go wrong while making, reading, writing or replaying noise.
#[derive(Debug, thiserror::Error)]
pub enum NoiseError {
    /// A standard deviation is negative, NaN or infinite.
    #[error("{name} noise: the standard deviation must be finite and not negative, got {value}")]
    InvalidStd {
        /// Which channel (`actuator[i]` or `sensor[i]`).
        name: String,
        /// The rejected value.
        value: f64,
    },
    /// The outlier settings are malformed.
    #[error("{name}: {reason}")]
    Outliers {
        /// The setting (`outlier_probability`, `outlier_std`, with an index).
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A noise CSV file is malformed.
    #[error("{}line {line}{}: {reason}", path_prefix(.path), column_suffix(.column))]
    Csv {
        /// The file, when the text came from one.
        path: Option<PathBuf>,
        /// The line, from 1 (the header is line 1).
        line: usize,
        /// The column, from 1, and its name, when the problem is in one value.
        column: Option<(usize, String)>,
        /// What is wrong.
        reason: String,
    },
    /// A replay has no row for a step the run needs.
    #[error(
        "the noise replay has no row for step {step}: it holds {len} rows, so the run can \
         last at most {len} steps"
    )]
    ReplayTooShort {
        /// The step that was asked for.
        step: usize,
        /// How many rows the replay holds.
        len: usize,
    },
    /// A replayed row has other channels than the run.
    #[error(
        "the noise of step {step} has {got} channels, the run needs {expected} \
         (actuator then sensor)"
    )]
    Channels {
        /// The step.
        step: usize,
        /// The channels the run needs.
        expected: usize,
        /// The channels the row has.
        got: usize,
    },
    /// A recorded start draw has another length than the run's state.
    #[error("the noise's start draw has {got} values, the run has {expected} states")]
    Start {
        /// The states of the run.
        expected: usize,
        /// The values of the draw.
        got: usize,
    },
    /// The recorded noise of the first measurement has another length than the sensor's
    /// outputs.
    #[error(
        "the noise of the first measurement has {got} values, the sensor has {expected} outputs"
    )]
    StartSensor {
        /// The outputs of the sensor.
        expected: usize,
        /// The values recorded.
        got: usize,
    },
    /// A step beyond the range of the Gaussian streams (2^36 steps) was asked for.
    #[error("step {step} is beyond the 2^36 steps the seeded noise streams can serve")]
    StepOutOfRange {
        /// The step that was asked for.
        step: usize,
    },
}

fn path_prefix(path: &Option<PathBuf>) -> String {
    match path {
        Some(p) => format!("{}: ", p.display()),
        None => String::new(),
    }
}

fn column_suffix(column: &Option<(usize, String)>) -> String {
    match column {
        Some((index, name)) => format!(", column {index} ({name})"),
        None => String::new(),
    }
}

/// Where a run's noise comes from.
// One source per run, made once and moved into the loop: its size costs nothing, and boxing
// the seeded streams would only add an indirection to every draw.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum NoiseSource {
    /// Seeded Gaussian noise.
    Gaussian(GaussianNoise),
    /// A recorded sequence: row `k` is the noise of step `k`.
    Replay(Vec<StepNoise>),
}

impl NoiseSource {
    /// Seeded Gaussian noise; see [`GaussianNoise::new`].
    pub fn gaussian(
        actuator_std: &[f64],
        sensor_std: &[f64],
        seed: u64,
    ) -> Result<Self, NoiseError> {
        GaussianNoise::new(actuator_std, sensor_std, seed).map(NoiseSource::Gaussian)
    }

    /// A replay of the noise CSV file at `path` with the columns of `channels` (see
    /// [`read_csv`]).
    pub fn replay_file(
        path: impl AsRef<Path>,
        channels: &NoiseChannels,
    ) -> Result<Self, NoiseError> {
        read_csv(path, channels).map(NoiseSource::Replay)
    }

    /// The noise of step `step`. A replay without a row for `step` returns
    /// [`NoiseError::ReplayTooShort`].
    pub fn sample(&mut self, step: usize) -> Result<StepNoise, NoiseError> {
        match self {
            NoiseSource::Gaussian(g) => g.sample(step),
            NoiseSource::Replay(rows) => {
                rows.get(step).cloned().ok_or(NoiseError::ReplayTooShort {
                    step,
                    len: rows.len(),
                })
            }
        }
    }

    /// How many steps the source can serve: `None` for Gaussian noise (practically
    /// unlimited), the number of rows for a replay.
    pub fn available_steps(&self) -> Option<usize> {
        match self {
            NoiseSource::Gaussian(_) => None,
            NoiseSource::Replay(rows) => Some(rows.len()),
        }
    }
}
