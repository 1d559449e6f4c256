//! Seeded Gaussian noise, one ChaCha8 stream per channel.

use super::{NoiseError, Outliers, StepNoise};
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Each step owns a window of `2^32` words of every stream (a normal draw uses a few).
const STEP_WORD_SHIFT: u32 = 32;

/// The ChaCha word position is 68 bits wide, so `2^36` step windows fit in a stream.
const MAX_GAUSSIAN_STEPS: u128 = 1 << (68 - STEP_WORD_SHIFT);

/// The start-draw streams are numbered from here (`START_STREAM_BASE + state`), apart from
/// the Gaussian channels' (`0, 1, ...`) and the outliers'
/// ([`OUTLIER_STREAM_BASE`](super::OUTLIER_STREAM_BASE)), so that drawing the start changes
/// no other draw.
pub const START_STREAM_BASE: u64 = 2 << 32;

/// The streams of the first measurement's sensor noise (with a drawn start) are numbered
/// from here (`START_SENSOR_STREAM_BASE + channel`), and its outliers' from
/// [`START_OUTLIER_STREAM_BASE`]: again apart from every other stream.
pub const START_SENSOR_STREAM_BASE: u64 = 3 << 32;

/// See [`START_SENSOR_STREAM_BASE`].
pub const START_OUTLIER_STREAM_BASE: u64 = 4 << 32;

/// Zero-mean Gaussian actuator and sensor noise from seeded ChaCha8 streams.
///
/// Channel `i` (the actuator channels first, then the sensor channels; the seed's are
/// 0: actuator `v`, 1: actuator `omega`, 2: range, 3: bearing) draws from
/// `ChaCha8Rng::seed_from_u64(seed)` with `set_stream(i)`; step `k` reads its draw from word
/// position `k * 2^32` of each stream, so [`GaussianNoise::sample`] is a pure function of the
/// seed and the step.
#[derive(Debug, Clone)]
pub struct GaussianNoise {
    actuator_std: Vec<f64>,
    sensor_std: Vec<f64>,
    seed: u64,
    streams: Vec<ChaCha8Rng>,
    normals: Vec<Normal<f64>>,
    outliers: Option<Outliers>,
    start: Vec<(ChaCha8Rng, Normal<f64>)>,
    /// The first measurement's sensor noise, one stream per channel, when the start is drawn.
    start_sensor: Vec<(ChaCha8Rng, Normal<f64>)>,
    /// Its outliers, when the start is drawn and the noise has outliers.
    start_outliers: Option<Outliers>,
}

impl GaussianNoise {
    /// Noise with standard deviations `actuator_std` (one per control) and `sensor_std`
    /// (one per measurement output), each finite and `>= 0` (zero means no noise on that
    /// channel), drawn from streams seeded by `seed`.
    pub fn new(actuator_std: &[f64], sensor_std: &[f64], seed: u64) -> Result<Self, NoiseError> {
        let names = (0..actuator_std.len())
            .map(|i| format!("actuator[{i}]"))
            .chain((0..sensor_std.len()).map(|i| format!("sensor[{i}]")));
        let mut normals = Vec::with_capacity(actuator_std.len() + sensor_std.len());
        for (name, &std) in names.zip(actuator_std.iter().chain(sensor_std)) {
            if !std.is_finite() || std < 0.0 {
                return Err(NoiseError::InvalidStd { name, value: std });
            }
            let normal = Normal::new(0.0, std).map_err(|_| NoiseError::InvalidStd {
                name: name.clone(),
                value: std,
            })?;
            normals.push(normal);
        }
        let streams = (0..normals.len())
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(i as u64);
                rng
            })
            .collect();
        Ok(Self {
            actuator_std: actuator_std.to_vec(),
            sensor_std: sensor_std.to_vec(),
            seed,
            streams,
            normals,
            outliers: None,
            start: Vec::new(),
            start_sensor: Vec::new(),
            start_outliers: None,
        })
    }

    /// The same noise with sensor outliers added (see [`Outliers`]): `probability` and
    /// `std` have one entry per sensor channel. The ordinary draws are unchanged.
    pub fn with_outliers(mut self, probability: &[f64], std: &[f64]) -> Result<Self, NoiseError> {
        if probability.len() != self.sensor_std.len() {
            return Err(NoiseError::Outliers {
                name: "outlier_probability".into(),
                reason: format!(
                    "has {} entries, the sensor has {} channels",
                    probability.len(),
                    self.sensor_std.len()
                ),
            });
        }
        self.outliers = Some(Outliers::new(probability, std, self.seed)?);
        self.start_outliers = self.draw_start_outliers()?;
        Ok(self)
    }

    /// The outliers of the first measurement: its own streams, with the ordinary outliers'
    /// probability and std, when the start is drawn.
    fn draw_start_outliers(&self) -> Result<Option<Outliers>, NoiseError> {
        match &self.outliers {
            Some(o) if !self.start.is_empty() => Outliers::on_streams(
                o.probability(),
                o.std(),
                self.seed,
                START_OUTLIER_STREAM_BASE,
            )
            .map(Some),
            _ => Ok(None),
        }
    }

    /// The same noise with a draw of the truth's first state: step 0's
    /// [`StepNoise::start`] holds one zero-mean Gaussian of std `std[i]` (finite, `>= 0`)
    /// per state `i`, from `ChaCha8Rng::seed_from_u64(seed)` with stream
    /// [`START_STREAM_BASE`]` + i` at word position 0. Step 0's
    /// [`StepNoise::start_sensor`] then holds the noise of the first measurement: per sensor
    /// channel `j` a Gaussian of that channel's std from stream
    /// [`START_SENSOR_STREAM_BASE`]` + j`, plus outliers as on every step (if the noise has
    /// them) from streams [`START_OUTLIER_STREAM_BASE`]` + j`, all at word position 0. The
    /// other draws are unchanged.
    pub fn with_start(mut self, std: &[f64]) -> Result<Self, NoiseError> {
        let mut start = Vec::with_capacity(std.len());
        for (i, &s) in std.iter().enumerate() {
            let invalid = || NoiseError::InvalidStd {
                name: format!("start[{i}]"),
                value: s,
            };
            if !s.is_finite() || s < 0.0 {
                return Err(invalid());
            }
            let normal = Normal::new(0.0, s).map_err(|_| invalid())?;
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
            rng.set_stream(START_STREAM_BASE + i as u64);
            start.push((rng, normal));
        }
        self.start_sensor = if start.is_empty() {
            // No state drawn, no start: the first measurement stays noise-free too.
            Vec::new()
        } else {
            let sensor_normals = &self.normals[self.actuator_std.len()..];
            sensor_normals
                .iter()
                .enumerate()
                .map(|(j, normal)| {
                    let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
                    rng.set_stream(START_SENSOR_STREAM_BASE + j as u64);
                    (rng, *normal)
                })
                .collect()
        };
        self.start = start;
        self.start_outliers = self.draw_start_outliers()?;
        Ok(self)
    }

    /// The sensor outliers, if any.
    pub fn outliers(&self) -> Option<&Outliers> {
        self.outliers.as_ref()
    }

    /// The actuator standard deviations.
    pub fn actuator_std(&self) -> &[f64] {
        &self.actuator_std
    }

    /// The sensor standard deviations.
    pub fn sensor_std(&self) -> &[f64] {
        &self.sensor_std
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The noise of step `step`: the same numbers for the same seed and step, whatever was
    /// sampled before.
    pub fn sample(&mut self, step: usize) -> Result<StepNoise, NoiseError> {
        if step as u128 >= MAX_GAUSSIAN_STEPS {
            return Err(NoiseError::StepOutOfRange { step });
        }
        let position = (step as u128) << STEP_WORD_SHIFT;
        let na = self.actuator_std.len();
        let mut draws = self
            .streams
            .iter_mut()
            .zip(&self.normals)
            .map(|(rng, normal)| {
                rng.set_word_pos(position);
                normal.sample(rng)
            });
        let actuator = draws.by_ref().take(na).collect();
        let mut sensor: Vec<f64> = draws.collect();
        if let Some(outliers) = &mut self.outliers {
            outliers.add_to(step, &mut sensor);
        }
        let first_draw = |streams: &mut Vec<(ChaCha8Rng, Normal<f64>)>| -> Vec<f64> {
            if step != 0 {
                return Vec::new();
            }
            streams
                .iter_mut()
                .map(|(rng, normal)| {
                    rng.set_word_pos(0);
                    normal.sample(rng)
                })
                .collect()
        };
        let start = first_draw(&mut self.start);
        let mut start_sensor = first_draw(&mut self.start_sensor);
        if let (Some(outliers), false) = (&mut self.start_outliers, start_sensor.is_empty()) {
            outliers.add_to(0, &mut start_sensor);
        }
        Ok(StepNoise {
            actuator,
            sensor,
            start,
            start_sensor,
        })
    }
}
