//! The rules of the top-level fields and the `[mpc]`, `[estimator]`, `[reference]` and
//! `[[obstacles]]` tables, and the placement of the start and the goal.

use super::{
    bounds, fail, finite, finite_all, horizon, inside, inside_all, length, non_negative_all,
    per_control, per_state, positive, positive_all, Check, MAX_NAME_LEN, MAX_STEPS,
};
use crate::scenario::{ReferenceKind, Scenario};

/// Every vector sized by the model has its size.
pub(super) fn lengths(s: &Scenario) -> Check {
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

pub(super) fn name(scenario: &Scenario) -> Check {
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

pub(super) fn timing(s: &Scenario) -> Check {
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

pub(super) fn top_level(s: &Scenario) -> Check {
    finite_all("start", &s.start)?;
    finite_all("goal", &s.goal)?;
    finite_all("goal_control", &s.goal_control)?;
    positive("goal_tolerance", s.goal_tolerance)?;
    positive("robot_diameter", s.robot_diameter)
}

pub(super) fn mpc(s: &Scenario) -> Check {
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

pub(super) fn estimator(s: &Scenario) -> Check {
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

pub(super) fn reference(s: &Scenario) -> Check {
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

/// The start and the goal within the MPC and estimator bounds, the goal control within the
/// MPC control bounds.
pub(super) fn placement(s: &Scenario) -> Check {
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

pub(super) fn obstacles(s: &Scenario) -> Check {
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
