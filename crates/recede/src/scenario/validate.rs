//! The rules a scenario must satisfy before it runs (see `Scenario::validate`).

use super::{ModelInfo, ReferenceKind, Scenario, ScenarioError, SensorConfig};
use crate::model::wrap_angle;

/// The longest MPC horizon or MHE window a scenario may ask for.
pub const MAX_HORIZON: usize = 10_000;

/// The most steps a scenario may run (`duration / dt`).
pub const MAX_STEPS: usize = 1_000_000;

/// The longest scenario name.
const MAX_NAME_LEN: usize = 64;

type Check = Result<(), ScenarioError>;

fn fail(field: impl Into<String>, reason: impl Into<String>) -> Check {
    Err(ScenarioError::invalid(field, reason))
}

/// `field[i]`.
fn at(field: &str, i: usize) -> String {
    format!("{field}[{i}]")
}

/// A finite number (not NaN, not infinite).
fn finite(field: &str, v: f64) -> Check {
    if v.is_nan() {
        fail(field, "must be a number, got nan")
    } else if v.is_infinite() {
        fail(field, format!("must be finite, got {v}"))
    } else {
        Ok(())
    }
}

fn finite_all(field: &str, v: &[f64]) -> Check {
    v.iter()
        .enumerate()
        .try_for_each(|(i, &x)| finite(&at(field, i), x))
}

fn positive(field: &str, v: f64) -> Check {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        fail(field, format!("must be positive, got {v}"))
    }
}

fn positive_all(field: &str, v: &[f64]) -> Check {
    v.iter()
        .enumerate()
        .try_for_each(|(i, &x)| positive(&at(field, i), x))
}

fn non_negative_all(field: &str, v: &[f64]) -> Check {
    v.iter().enumerate().try_for_each(|(i, &x)| {
        let f = at(field, i);
        finite(&f, x)?;
        if x >= 0.0 {
            Ok(())
        } else {
            fail(f, format!("must not be negative, got {x}"))
        }
    })
}

/// A vector of exactly `n` entries, what they are named in `what`.
fn length(field: &str, v: &[f64], n: usize, what: &str) -> Check {
    if v.len() == n {
        Ok(())
    } else {
        fail(
            field,
            format!("has {} entries, expected {n} ({what})", v.len()),
        )
    }
}

/// `one per state of the unicycle: px, py, theta`.
fn per_state(info: &ModelInfo) -> String {
    format!(
        "one per state of the {}: {}",
        info.kind,
        info.states.join(", ")
    )
}

/// `one per control of the unicycle: v, omega`.
fn per_control(info: &ModelInfo) -> String {
    format!(
        "one per control of the {}: {}",
        info.kind,
        info.controls.join(", ")
    )
}

/// Every vector sized by the model has its size.
fn lengths(s: &Scenario) -> Check {
    let info = s.model_info();
    let (nx, nu) = (info.states.len(), info.controls.len());
    let (xs, us) = (per_state(&info), per_control(&info));
    let (m, e) = (&s.mpc, &s.estimator);
    for (field, v, n, what) in [
        ("start", &s.start, nx, &xs),
        ("goal", &s.goal, nx, &xs),
        ("goal_control", &s.goal_control, nu, &us),
        ("mpc.state_weight", &m.state_weight, nx, &xs),
        ("mpc.control_weight", &m.control_weight, nu, &us),
        ("mpc.terminal_weight", &m.terminal_weight, nx, &xs),
        ("mpc.state_lower", &m.state_lower, nx, &xs),
        ("mpc.state_upper", &m.state_upper, nx, &xs),
        ("mpc.control_lower", &m.control_lower, nu, &us),
        ("mpc.control_upper", &m.control_upper, nu, &us),
        ("estimator.prior_std", &e.prior_std, nx, &xs),
        ("estimator.state_lower", &e.state_lower, nx, &xs),
        ("estimator.state_upper", &e.state_upper, nx, &xs),
        ("estimator.control_lower", &e.control_lower, nu, &us),
        ("estimator.control_upper", &e.control_upper, nu, &us),
        ("noise.actuator_std", &s.noise.actuator_std, nu, &us),
    ] {
        length(field, v, n, what)?;
    }
    if let Some(from) = &s.reference.from {
        length("reference.from", from, 2, "the line's start [px, py]")?;
    }
    Ok(())
}

/// The sensors: the seed's default needs `noise.sensor_std`; listed sensors bring their
/// own std, read the model's planar pose, and the heading sensor its heading.
fn sensors(s: &Scenario) -> Check {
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
            super::equations::check_sensor(e, &info, &base)?;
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

fn horizon(field: &str, n: usize) -> Check {
    if n == 0 {
        fail(field, "must be at least 1, got 0")
    } else if n > MAX_HORIZON {
        fail(field, format!("must be at most {MAX_HORIZON}, got {n}"))
    } else {
        Ok(())
    }
}

/// Box bounds: no NaN, `lower < upper` component-wise (so neither is infinite the wrong way).
fn bounds(lower_field: &str, upper_field: &str, lower: &[f64], upper: &[f64]) -> Check {
    for (i, (&lo, &up)) in lower.iter().zip(upper).enumerate() {
        let (lf, uf) = (at(lower_field, i), at(upper_field, i));
        if lo.is_nan() {
            return fail(lf, "must be a number (a bound may be -inf or inf), got nan");
        }
        if up.is_nan() {
            return fail(uf, "must be a number (a bound may be -inf or inf), got nan");
        }
        if lo == f64::INFINITY {
            return fail(lf, "a lower bound cannot be inf (use -inf for none)");
        }
        if up == f64::NEG_INFINITY {
            return fail(uf, "an upper bound cannot be -inf (use inf for none)");
        }
        if lo >= up {
            return fail(lf, format!("must be below {uf} = {up}, got {lo}"));
        }
    }
    Ok(())
}

/// `value` (the TOML field `field`, shown as `shown`) within `[lower, upper]`, the bounds
/// given by the fields `lower_field` and `upper_field`.
fn inside(
    field: &str,
    value: f64,
    shown: &str,
    (lower, upper): (f64, f64),
    (lower_field, upper_field): (&str, &str),
) -> Check {
    if value >= lower && value <= upper {
        Ok(())
    } else {
        fail(
            field,
            format!("{shown} is outside [{lower}, {upper}] ({lower_field} .. {upper_field})"),
        )
    }
}

fn name(scenario: &Scenario) -> Check {
    let n = &scenario.name;
    let ok_chars = n
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if n.is_empty() || n.len() > MAX_NAME_LEN || !ok_chars || n.starts_with('.') {
        return fail(
            "name",
            format!(
                "must be 1 to {MAX_NAME_LEN} letters, digits, '-', '_' or '.', not starting \
                 with '.', got {n:?}"
            ),
        );
    }
    Ok(())
}

fn timing(s: &Scenario) -> Check {
    positive("dt", s.dt)?;
    positive("duration", s.duration)?;
    let steps = (s.duration / s.dt).round();
    if steps < 1.0 {
        return fail(
            "duration",
            format!(
                "must be at least one sample time dt = {}, got {}",
                s.dt, s.duration
            ),
        );
    }
    if steps > MAX_STEPS as f64 {
        return fail(
            "duration",
            format!(
                "gives {steps} steps of dt = {}, more than the limit of {MAX_STEPS}",
                s.dt
            ),
        );
    }
    Ok(())
}

fn top_level(s: &Scenario) -> Check {
    finite_all("start", &s.start)?;
    finite_all("goal", &s.goal)?;
    finite_all("goal_control", &s.goal_control)?;
    positive("goal_tolerance", s.goal_tolerance)?;
    positive("robot_diameter", s.robot_diameter)
}

fn mpc(s: &Scenario) -> Check {
    let m = &s.mpc;
    horizon("mpc.horizon", m.horizon)?;
    non_negative_all("mpc.state_weight", &m.state_weight)?;
    positive_all("mpc.control_weight", &m.control_weight)?;
    non_negative_all("mpc.terminal_weight", &m.terminal_weight)?;
    if m.state_weight
        .iter()
        .chain(&m.terminal_weight)
        .all(|&w| w == 0.0)
    {
        return fail(
            "mpc.state_weight",
            "some state weight (mpc.state_weight or mpc.terminal_weight) must be positive, \
             or the controller ignores the goal",
        );
    }
    bounds(
        "mpc.state_lower",
        "mpc.state_upper",
        &m.state_lower,
        &m.state_upper,
    )?;
    bounds(
        "mpc.control_lower",
        "mpc.control_upper",
        &m.control_lower,
        &m.control_upper,
    )
}

fn estimator(s: &Scenario) -> Check {
    let e = &s.estimator;
    horizon("estimator.horizon", e.horizon)?;
    positive_all("estimator.prior_std", &e.prior_std)?;
    bounds(
        "estimator.state_lower",
        "estimator.state_upper",
        &e.state_lower,
        &e.state_upper,
    )?;
    bounds(
        "estimator.control_lower",
        "estimator.control_upper",
        &e.control_lower,
        &e.control_upper,
    )
}

/// The weight `1/std` or `1/std^2` of each std must be a finite number, and so must its
/// variance `std^2` (the EKF's covariances).
fn weights_finite(field: &str, stds: &[f64], weighting: super::Weighting) -> Check {
    let rule = match weighting {
        super::Weighting::InverseStd => "1/std",
        super::Weighting::InverseCovariance => "1/std^2",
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

fn noise(s: &Scenario) -> Check {
    positive_all("noise.actuator_std", &s.noise.actuator_std)?;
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

fn reference(s: &Scenario) -> Check {
    let r = &s.reference;
    match r.kind {
        ReferenceKind::Goal => {
            if r.from.is_some() {
                return fail(
                    "reference.from",
                    "only allowed with reference.kind = \"line\"",
                );
            }
            if r.speed.is_some() {
                return fail(
                    "reference.speed",
                    "only allowed with reference.kind = \"line\"",
                );
            }
            Ok(())
        }
        ReferenceKind::Line => {
            let Some(from) = r.from.as_deref() else {
                return fail(
                    "reference.from",
                    "missing: reference.kind = \"line\" needs the line's start [px, py]",
                );
            };
            let Some(speed) = r.speed else {
                return fail(
                    "reference.speed",
                    "missing: reference.kind = \"line\" needs the speed along the line",
                );
            };
            let Some(pose) = s.model_info().pose else {
                return fail(
                    "reference.kind",
                    "a line reference needs a model with a planar position",
                );
            };
            let (ix, iy) = (pose.x, pose.y);
            finite_all("reference.from", from)?;
            positive("reference.speed", speed)?;
            if from[0] == s.goal[ix] && from[1] == s.goal[iy] {
                return fail(
                    "reference.from",
                    format!(
                        "must differ from the goal position [{}, {}]: the line ends at the goal",
                        s.goal[ix], s.goal[iy]
                    ),
                );
            }
            let m = &s.mpc;
            inside_all(
                "reference.from",
                from,
                "mpc.state",
                (
                    &[m.state_lower[ix], m.state_lower[iy]],
                    &[m.state_upper[ix], m.state_upper[iy]],
                ),
                None,
            )?;
            inside(
                "reference.speed",
                speed,
                &speed.to_string(),
                (s.mpc.control_lower[0], s.mpc.control_upper[0]),
                ("mpc.control_lower[0]", "mpc.control_upper[0]"),
            )
        }
    }
}

/// Every component of `values` (the TOML field `field`) within the bounds `lower`, `upper`
/// given by the fields `{bounds}_lower` and `{bounds}_upper`; the component `wrapped` (an
/// angle) is compared after wrapping to (-pi, pi].
fn inside_all(
    field: &str,
    values: &[f64],
    bounds: &str,
    (lower, upper): (&[f64], &[f64]),
    wrapped: Option<usize>,
) -> Check {
    let (lower_field, upper_field) = (format!("{bounds}_lower"), format!("{bounds}_upper"));
    for (i, ((&x, &lo), &up)) in values.iter().zip(lower).zip(upper).enumerate() {
        let (value, shown) = if wrapped == Some(i) {
            let w = wrap_angle(x);
            if w == x {
                (w, format!("{w}"))
            } else {
                (w, format!("{x} (wrapped: {w})"))
            }
        } else {
            (x, x.to_string())
        };
        inside(
            &at(field, i),
            value,
            &shown,
            (lo, up),
            (&at(&lower_field, i), &at(&upper_field, i)),
        )?;
    }
    Ok(())
}

/// The start and the goal within the MPC and estimator bounds, the goal control within the
/// MPC control bounds.
fn placement(s: &Scenario) -> Check {
    let (m, e) = (&s.mpc, &s.estimator);
    let heading = s.model_info().pose.and_then(|p| p.heading);
    for (field, x) in [("start", &s.start), ("goal", &s.goal)] {
        inside_all(
            field,
            x,
            "mpc.state",
            (&m.state_lower, &m.state_upper),
            None,
        )?;
        // The estimator sees the heading wrapped to (-pi, pi].
        inside_all(
            field,
            x,
            "estimator.state",
            (&e.state_lower, &e.state_upper),
            heading,
        )?;
    }
    inside_all(
        "goal_control",
        &s.goal_control,
        "mpc.control",
        (&m.control_lower, &m.control_upper),
        None,
    )
}

fn obstacles(s: &Scenario) -> Check {
    let pose = s.model_info().pose;
    for (k, o) in s.obstacles.iter().enumerate() {
        let base = format!("obstacles[{k}]");
        finite(&format!("{base}.x"), o.x)?;
        finite(&format!("{base}.y"), o.y)?;
        positive(&format!("{base}.diameter"), o.diameter)?;
        let clearance = o.clearance(s.robot_diameter);
        let Some(pose) = pose else {
            return fail(base, "obstacles need a model with a planar position");
        };
        for (field, x) in [("start", &s.start), ("goal", &s.goal)] {
            let p = [x[pose.x], x[pose.y]];
            let distance = (p[0] - o.x).hypot(p[1] - o.y);
            if distance < clearance {
                return fail(
                    field,
                    format!(
                        "the robot at ({}, {}) overlaps {base} at ({}, {}): the centres are \
                         {distance} apart, less than the clearance (robot_diameter + \
                         diameter) / 2 = {clearance}",
                        p[0], p[1], o.x, o.y
                    ),
                );
            }
        }
    }
    Ok(())
}

/// All rules, in the order of the file: the first broken one is reported.
pub(super) fn validate(s: &Scenario) -> Check {
    name(s)?;
    timing(s)?;
    super::equations::check_model(&s.model)?;
    lengths(s)?;
    top_level(s)?;
    mpc(s)?;
    estimator(s)?;
    sensors(s)?;
    noise(s)?;
    reference(s)?;
    placement(s)?;
    obstacles(s)
}
