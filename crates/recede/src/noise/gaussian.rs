//! Seeded Gaussian noise, one ChaCha8 stream per channel.

use super::{NoiseError, StepNoise};
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Each step owns a window of `2^32` words of every stream (a normal draw uses a few).
const STEP_WORD_SHIFT: u32 = 32;

/// The ChaCha word position is 68 bits wide, so `2^36` step windows fit in a stream.
const MAX_GAUSSIAN_STEPS: u128 = 1 << (68 - STEP_WORD_SHIFT);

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
        })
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
        let sensor = draws.collect();
        Ok(StepNoise { actuator, sensor })
    }
}
