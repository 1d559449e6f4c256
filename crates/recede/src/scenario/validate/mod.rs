//! The rules a scenario must satisfy before it runs (see `Scenario::validate`).

mod sensing;
mod tables;

use super::{ModelInfo, Scenario, ScenarioError};
use crate::model::wrap_angle;
use sensing::{noise, robust, sensors};
use tables::{estimator, lengths, mpc, name, obstacles, placement, reference, timing, top_level};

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

/// All rules, in the order of the file: the first broken one is reported.
pub(super) fn validate(s: &Scenario) -> Check {
    name(s)?;
    timing(s)?;
    super::equations::check_model(&s.model, s.integrator)?;
    lengths(s)?;
    top_level(s)?;
    mpc(s)?;
    estimator(s)?;
    sensors(s)?;
    noise(s)?;
    robust(s)?;
    reference(s)?;
    placement(s)?;
    obstacles(s)
}
