//! What the noise tests share: a step's draws as bits, and the sample statistics the
//! spread and independence checks use.

use super::StepNoise;

/// The ordinary draws of a step (actuators, then sensors) as bits.
pub(super) fn bits(n: &StepNoise) -> Vec<u64> {
    n.actuator
        .iter()
        .chain(&n.sensor)
        .map(|v| v.to_bits())
        .collect()
}

/// Every number of a step, the start draw and the first measurement's noise included, as
/// bits.
pub(super) fn all_bits(n: &StepNoise) -> Vec<u64> {
    n.actuator
        .iter()
        .chain(&n.sensor)
        .chain(&n.start)
        .chain(&n.start_sensor)
        .map(|v| v.to_bits())
        .collect()
}

/// The sample mean.
pub(super) fn sample_mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// The sample standard deviation (divided by `n - 1`).
pub(super) fn std_dev(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    let m = sample_mean(values);
    (values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

/// The sample correlation of two equally long series.
pub(super) fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let (ma, mb) = (sample_mean(a), sample_mean(b));
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}
