//! Sensor outliers: per channel, a probability and a magnitude, from seeded streams of their
//! own.

use super::NoiseError;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Bernoulli, Distribution, Normal};

/// The outlier streams are numbered from here, far from the Gaussian channels' streams
/// (`0, 1, ...`), so that adding outliers changes no other draw.
pub const OUTLIER_STREAM_BASE: u64 = 1 << 32;

/// Each step owns a window of `2^32` words of every outlier stream, as for the Gaussian
/// channels.
const STEP_WORD_SHIFT: u32 = 32;

/// Outliers on the sensor channels of [`super::GaussianNoise`].
///
/// At every step, sensor channel `i` is an outlier with probability `probability[i]`; an
/// outlier adds a zero-mean Gaussian of std `std[i]` to that channel's ordinary noise. Both
/// draws come from `ChaCha8Rng::seed_from_u64(seed)` with stream
/// [`OUTLIER_STREAM_BASE`]` + i`, step `k` reading from word position `k * 2^32`: a pure
/// function of `(seed, channel, step)`, independent of the ordinary noise, which stays
/// exactly what it is without outliers.
#[derive(Debug, Clone)]
pub struct Outliers {
    probability: Vec<f64>,
    std: Vec<f64>,
    streams: Vec<ChaCha8Rng>,
    coins: Vec<Bernoulli>,
    normals: Vec<Normal<f64>>,
}

impl Outliers {
    /// Outliers with `probability[i]` in `[0, 1]` and std `std[i]` (finite, `>= 0`) on
    /// sensor channel `i`, seeded by `seed`; the two slices have one entry per channel.
    pub fn new(probability: &[f64], std: &[f64], seed: u64) -> Result<Self, NoiseError> {
        Self::on_streams(probability, std, seed, OUTLIER_STREAM_BASE)
    }

    /// The same outliers drawn from streams `base + i` instead of
    /// [`OUTLIER_STREAM_BASE`]` + i` (the first measurement's, with a drawn start).
    pub(crate) fn on_streams(
        probability: &[f64],
        std: &[f64],
        seed: u64,
        base: u64,
    ) -> Result<Self, NoiseError> {
        if probability.len() != std.len() {
            return Err(NoiseError::Outliers {
                name: "outlier_std".into(),
                reason: format!(
                    "has {} entries, the probabilities {}",
                    std.len(),
                    probability.len()
                ),
            });
        }
        let mut coins = Vec::with_capacity(probability.len());
        let mut normals = Vec::with_capacity(probability.len());
        for (i, (&p, &s)) in probability.iter().zip(std).enumerate() {
            let coin = Bernoulli::new(p).map_err(|_| NoiseError::Outliers {
                name: format!("outlier_probability[{i}]"),
                reason: format!("must be in [0, 1], got {p}"),
            })?;
            if !s.is_finite() || s < 0.0 {
                return Err(NoiseError::InvalidStd {
                    name: format!("outlier[{i}]"),
                    value: s,
                });
            }
            let normal = Normal::new(0.0, s).map_err(|_| NoiseError::InvalidStd {
                name: format!("outlier[{i}]"),
                value: s,
            })?;
            coins.push(coin);
            normals.push(normal);
        }
        let streams = (0..probability.len())
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(base + i as u64);
                rng
            })
            .collect();
        Ok(Self {
            probability: probability.to_vec(),
            std: std.to_vec(),
            streams,
            coins,
            normals,
        })
    }

    /// The outlier probability of each sensor channel.
    pub fn probability(&self) -> &[f64] {
        &self.probability
    }

    /// The outlier std of each sensor channel.
    pub fn std(&self) -> &[f64] {
        &self.std
    }

    /// The outliers of step `step`, one per channel: `Some(value)` for a channel that is an
    /// outlier at this step, `None` otherwise. (The caller has checked the step range.)
    pub fn draw(&mut self, step: usize) -> Vec<Option<f64>> {
        let position = (step as u128) << STEP_WORD_SHIFT;
        self.streams
            .iter_mut()
            .zip(self.coins.iter().zip(&self.normals))
            .map(|(rng, (coin, normal))| {
                rng.set_word_pos(position);
                coin.sample(rng).then(|| normal.sample(rng))
            })
            .collect()
    }

    /// Adds the outliers of step `step` to the sensor noise `sensor` (one value per
    /// channel); a channel without an outlier is left bit for bit as it was.
    pub fn add_to(&mut self, step: usize, sensor: &mut [f64]) {
        for (value, outlier) in sensor.iter_mut().zip(self.draw(step)) {
            if let Some(o) = outlier {
                *value += o;
            }
        }
    }
}
