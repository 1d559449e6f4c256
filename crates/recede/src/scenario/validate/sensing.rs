//! The rules of the sensors and the `[noise]` table.

use super::{
    at, fail, finite_all, length, non_negative_all, per_state, positive, positive_all, Check,
};
use crate::scenario::{Scenario, ScenarioError, SensorConfig, Weighting};

/// The sensors: the seed's default needs `noise.sensor_std`; listed sensors bring their
/// own std, read the model's planar pose, and the heading sensor its heading.
pub(super) fn sensors(s: &Scenario) -> Check {
    let info = s.model_info();
    if s.sensors.is_empty() {
        let Some(std) = &s.noise.sensor_std else {
            return fail(
                "noise.sensor_std",
                "missing: without [[sensors]] the seed's range-bearing sensor needs its                  noise [range, bearing]",
            );
        };
        length(
            "noise.sensor_std",
            std,
            2,
            "[range, bearing] of the seed's sensor",
        )?;
        return positive_all("noise.sensor_std", std);
    }
    if s.noise.sensor_std.is_some() {
        return fail(
            "noise.sensor_std",
            "not allowed with [[sensors]]: give each sensor its own std",
        );
    }
    for (k, sensor) in s.sensors.iter().enumerate() {
        let base = format!("sensors[{k}]");
        if let SensorConfig::Equations(e) = sensor {
            crate::scenario::equations::check_sensor(e, &info, &base)?;
            continue;
        }
        let Some(pose) = info.pose else {
            return fail(
                format!("{base}.kind"),
                format!(
                    "the {} has no planar position for a {} sensor to read",
                    info.kind,
                    sensor.kind()
                ),
            );
        };
        match sensor {
            SensorConfig::RangeBearing { landmarks, std } => {
                if landmarks.is_empty() {
                    return fail(format!("{base}.landmarks"), "needs at least one landmark");
                }
                for (l, m) in landmarks.iter().enumerate() {
                    let f = format!("{base}.landmarks[{l}]");
                    length(&f, m, 2, "a landmark [x, y]")?;
                    finite_all(&f, m)?;
                }
                let f = format!("{base}.std");
                length(&f, std, 2, "[range, bearing]")?;
                positive_all(&f, std)?;
            }
            SensorConfig::Position { std } => {
                let f = format!("{base}.std");
                length(&f, std, 2, "[x, y]")?;
                positive_all(&f, std)?;
            }
            SensorConfig::Equations(_) => {}
            SensorConfig::Heading { std } => {
                if pose.heading.is_none() {
                    return fail(
                        format!("{base}.kind"),
                        format!("the {} has no heading state to measure", info.kind),
                    );
                }
                positive(&format!("{base}.std"), *std)?;
            }
        }
    }
    Ok(())
}

/// The weight `1/std` or `1/std^2` of each std must be a finite number, and so must its
/// variance `std^2` (the EKF's covariances).
fn weights_finite(field: &str, stds: &[f64], weighting: Weighting) -> Check {
    let rule = match weighting {
        Weighting::InverseStd => "1/std",
        Weighting::InverseCovariance => "1/std^2",
    };
    for (i, &std) in stds.iter().enumerate() {
        let w = weighting.weight(std);
        if !w.is_finite() {
            return fail(
                at(field, i),
                format!("is too small: its weight {rule} = {w} overflows, got {std}"),
            );
        }
        let variance = std * std;
        if !variance.is_finite() {
            return fail(
                at(field, i),
                format!("is too large: its variance std^2 = {variance} overflows, got {std:e}"),
            );
        }
    }
    Ok(())
}

pub(super) fn noise(s: &Scenario) -> Check {
    positive_all("noise.actuator_std", &s.noise.actuator_std)?;
    if !s.noise.start_std.is_empty() {
        let info = s.model_info();
        let what = per_state(&info);
        length(
            "noise.start_std",
            &s.noise.start_std,
            info.states.len(),
            &what,
        )?;
        non_negative_all("noise.start_std", &s.noise.start_std)?;
    }
    let w = s.estimator.weighting;
    weights_finite("noise.actuator_std", &s.noise.actuator_std, w)?;
    if s.sensors.is_empty() {
        if let Some(std) = &s.noise.sensor_std {
            weights_finite("noise.sensor_std", std, w)?;
        }
    }
    for (k, sensor) in s.sensors.iter().enumerate() {
        let std = match sensor {
            SensorConfig::RangeBearing { std, .. } | SensorConfig::Position { std } => std.clone(),
            SensorConfig::Heading { std } => vec![*std],
            SensorConfig::Equations(e) => e.std.clone(),
        };
        let field = format!("sensors[{k}].std");
        if let SensorConfig::Heading { .. } = sensor {
            // A scalar: name it without an index.
            if let Err(e) = weights_finite(&field, &std, w) {
                let ScenarioError::Invalid { reason, .. } = e else {
                    return Err(e);
                };
                return fail(field, reason);
            }
        } else {
            weights_finite(&field, &std, w)?;
        }
    }
    weights_finite("estimator.prior_std", &s.estimator.prior_std, w)
}

/// `estimator.huber` and the outliers of `[noise]`: one entry per measurement output each;
/// a Huber threshold is positive (`inf` for a quadratic channel) and gives a usable
/// library threshold, an outlier probability lies in `[0, 1]` and an outlier std is finite
/// and not negative, given exactly when the probabilities are.
pub(super) fn robust(s: &Scenario) -> Check {
    let outputs = s.sensor_std().len();
    let what = "one per measurement output, in the order of the sensor noise channels";
    let huber = &s.estimator.huber;
    if !huber.is_empty() {
        length("estimator.huber", huber, outputs, what)?;
        for (i, &c) in huber.iter().enumerate() {
            let f = at("estimator.huber", i);
            if c.is_nan() || c <= 0.0 {
                return fail(
                    f,
                    format!("must be positive (inf: a quadratic channel), got {c}"),
                );
            }
        }
        for (i, loss) in s.measurement_losses().iter().enumerate() {
            if !loss.is_valid() {
                return fail(
                    at("estimator.huber", i),
                    format!(
                        "gives an unusable threshold {loss:?} for the channel's std and weight, \
                         got {}",
                        huber[i]
                    ),
                );
            }
        }
    }
    let n = &s.noise;
    match (n.outlier_probability.is_empty(), n.outlier_std.is_empty()) {
        (true, true) => return Ok(()),
        (false, true) => {
            return fail(
                "noise.outlier_std",
                "missing: noise.outlier_probability needs the std of each channel's outliers",
            )
        }
        (true, false) => {
            return fail(
                "noise.outlier_probability",
                "missing: noise.outlier_std needs the probability of each channel's outliers",
            )
        }
        (false, false) => {}
    }
    length(
        "noise.outlier_probability",
        &n.outlier_probability,
        outputs,
        what,
    )?;
    length("noise.outlier_std", &n.outlier_std, outputs, what)?;
    for (i, &p) in n.outlier_probability.iter().enumerate() {
        if !(0.0..=1.0).contains(&p) {
            return fail(
                at("noise.outlier_probability", i),
                format!("must be in [0, 1], got {p}"),
            );
        }
    }
    non_negative_all("noise.outlier_std", &n.outlier_std)
}
