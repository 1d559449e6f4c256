use super::*;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// The preset `name`'s text with the one occurrence of `from` replaced by `to`.
pub(super) fn edited(name: &str, from: &str, to: &str) -> String {
    let text = builtin_toml(name).unwrap();
    assert_eq!(
        text.matches(from).count(),
        1,
        "{from:?} must occur once in {name}"
    );
    text.replacen(from, to, 1)
}

/// The error message of the preset `name` edited so.
pub(super) fn error_of(name: &str, from: &str, to: &str) -> String {
    match Scenario::from_toml_str(&edited(name, from, to)) {
        Ok(_) => panic!("{name} with {to:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

pub(super) fn seed_error(from: &str, to: &str) -> String {
    error_of("seed", from, to)
}

/// A validation error's (field, message).
pub(super) fn invalid(s: &Scenario) -> (String, String) {
    let e = s.validate().unwrap_err();
    (e.field().expect("a field").to_string(), e.to_string())
}

fn seed() -> Scenario {
    Scenario::builtin("seed").unwrap()
}

// ---------------------------------------------------------------------------------------
// Presets

#[test]
fn presets_parse_validate_and_carry_their_names() {
    assert_eq!(
        builtin_names(),
        [
            "seed",
            "workshop",
            "tracking",
            "obstacle",
            "car",
            "landmarks",
            "dynamic",
            "pendulum",
            "outliers"
        ]
    );
    assert_eq!(DEFAULT_SCENARIO, "seed");
    for name in builtin_names() {
        let s = Scenario::builtin(name).unwrap();
        assert_eq!(s.name, *name);
        assert!(!s.description.is_empty());
        assert!(builtin_toml(name).unwrap().starts_with("# recede scenario"));
    }
}

fn assert_bit_equal(a: &Scenario, b: &Scenario) {
    assert_eq!(a, b);
    // PartialEq treats 0.0 == -0.0; the text form does not.
    assert_eq!(a.to_toml_string().unwrap(), b.to_toml_string().unwrap());
}

#[test]
fn presets_round_trip_through_toml_exactly() {
    for name in builtin_names() {
        let s = Scenario::builtin(name).unwrap();
        let text = s.to_toml_string().unwrap();
        let back = Scenario::from_toml_str(&text).unwrap();
        assert_bit_equal(&s, &back);
        assert_eq!(
            back.to_toml_string().unwrap(),
            text,
            "{name}: not idempotent"
        );
    }
}

#[test]
fn awkward_floats_round_trip_bit_for_bit() {
    let mut s = seed();
    s.dt = 0.1 + 0.2;
    s.duration = 40.000000000000014;
    s.mpc.state_weight = vec![1e-300, 5e-324, 1.7976931348623157e308];
    s.mpc.control_weight = vec![f64::MIN_POSITIVE, 1.0 / 3.0];
    s.start = vec![-0.0, 1e-7, -PI / 3.0];
    s.goal = vec![3.5000000000000004, 3.4999999999999996, 0.1];
    s.description = "quotes \" and \\ and\nnew lines, 'single' too".into();
    s.validate().unwrap();
    let back = Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap();
    assert_bit_equal(&s, &back);
    assert_eq!(back.start[0].to_bits(), (-0.0f64).to_bits());
    assert_eq!(back.mpc.state_weight[1].to_bits(), 5e-324f64.to_bits());
}

#[test]
fn seed_preset_has_the_seed_numbers() {
    let s = seed();
    assert_eq!(s.dt, 0.1);
    assert_eq!(s.integrator, Integrator::Euler);
    assert_eq!(s.steps_limit(), 400);
    assert_eq!(s.start, [0.0, 0.0, 0.0]);
    assert_eq!(s.goal, [3.5, 3.5, 0.0]);
    assert_eq!(s.goal_control, [0.0, 0.0]);
    assert_eq!(s.goal_tolerance, 0.005);
    assert_eq!(s.mpc.horizon, 30);
    assert_eq!(s.mpc.state_weight, [1.0, 5.0, 0.5]);
    assert_eq!(s.mpc.control_weight, [0.05, 0.05]);
    assert_eq!(s.mpc.terminal_weight, [0.0; 3]);
    assert_eq!(s.mpc.state_lower, [-4.0, -4.0, f64::NEG_INFINITY]);
    assert_eq!(s.mpc.state_upper, [4.0, 4.0, f64::INFINITY]);
    assert_eq!(s.mpc.control_lower, [-0.6, -FRAC_PI_4]);
    assert_eq!(s.mpc.control_upper, [0.6, FRAC_PI_4]);
    assert_eq!(s.estimator.kind, EstimatorKind::Mhe);
    assert_eq!(s.estimator.horizon, 30);
    assert_eq!(s.estimator.weighting, Weighting::InverseStd);
    assert_eq!(s.estimator.startup, Startup::Seed);
    assert_eq!(s.estimator.state_lower, [-4.0, -4.0, -FRAC_PI_2]);
    assert_eq!(s.estimator.state_upper, [4.0, 4.0, FRAC_PI_2]);
    assert_eq!(s.estimator.control_lower, s.mpc.control_lower);
    assert_eq!(s.estimator.control_upper, s.mpc.control_upper);
    let deg = PI / 180.0;
    for (got, want) in s.noise.actuator_std.iter().zip([0.001, 1.5 * deg]) {
        assert!((got - want).abs() < 1e-17);
    }
    assert_eq!(s.noise.sensor_std.as_ref(), Some(&s.noise.actuator_std));
    assert!(s.obstacles.is_empty());
    assert_eq!(s.reference, ReferenceConfig::default());
}

#[test]
fn workshop_tracking_and_obstacle_presets_have_their_numbers() {
    let deg = PI / 180.0;
    let close = |a: f64, b: f64| (a - b).abs() < 1e-15;

    let w = Scenario::builtin("workshop").unwrap();
    assert_eq!((w.dt, w.mpc.horizon, w.estimator.horizon), (0.2, 10, 6));
    assert_eq!(w.steps_limit(), 100);
    assert_eq!(w.mpc.state_weight, [1.0, 5.0, 0.1]);
    assert_eq!(w.mpc.control_weight, [0.5, 0.05]);
    assert_eq!(w.start, [0.1, 0.1, 0.0]);
    assert_eq!(w.goal, [1.5, 1.5, 0.0]);
    assert_eq!(w.goal_tolerance, 0.05);
    assert_eq!(w.mpc.state_lower[..2], [-2.0, -2.0]);
    // The heading is free and the start-up honest (with its arrival cost): with the seed's
    // +-pi/2 bound and no arrival cost the heading estimate is lost once the robot stops.
    assert_eq!(w.estimator.state_upper, [2.0, 2.0, f64::INFINITY]);
    assert_eq!(w.estimator.startup, Startup::Growing);
    assert_eq!(w.estimator.weighting, Weighting::InverseCovariance);
    assert!(close(w.noise.actuator_std[1], 2.0 * deg) && w.noise.actuator_std[0] == 0.005);
    assert!(
        close(w.noise.sensor_std.as_ref().unwrap()[1], 2.0 * deg)
            && w.noise.sensor_std.as_ref().unwrap()[0] == 0.1
    );

    let t = Scenario::builtin("tracking").unwrap();
    assert_eq!((t.dt, t.mpc.horizon, t.estimator.horizon), (0.1, 50, 50));
    assert_eq!(t.mpc.state_weight, [1.0, 5.0, 0.75]);
    assert_eq!(t.mpc.control_weight, [0.05, 0.05]);
    assert_eq!(t.start, [0.5, 0.5, 0.0]);
    assert_eq!(t.goal, [12.0, 1.0, 0.0]);
    assert_eq!(t.goal_tolerance, 0.5);
    assert_eq!(t.mpc.state_lower[..2], [-20.0, -2.0]);
    assert_eq!(t.mpc.state_upper[..2], [20.0, 2.0]);
    for std in [
        t.noise.actuator_std.clone(),
        t.noise.sensor_std.clone().unwrap(),
    ] {
        assert!(std[0] == 0.001 && close(std[1], 0.2 * deg));
    }

    let o = Scenario::builtin("obstacle").unwrap();
    assert_eq!((o.dt, o.mpc.horizon, o.estimator.horizon), (0.2, 14, 6));
    assert_eq!(o.start, [0.0; 3]);
    assert_eq!(o.goal, [1.5, 1.5, 0.0]);
    assert_eq!(o.mpc.state_weight, w.mpc.state_weight);
    assert_eq!(o.noise, w.noise);
    assert_eq!(o.robot_diameter, 0.3);
    assert_eq!(
        o.obstacles,
        [Obstacle {
            x: 0.5,
            y: 0.5,
            diameter: 0.3
        }]
    );
    let c = o.obstacle_constraints();
    assert_eq!(c.len(), 1);
    assert_eq!((c[0].x, c[0].y), (0.5, 0.5));
    assert!(close(c[0].clearance, 0.3));
}

#[test]
fn unknown_preset_lists_the_known_ones() {
    let err = Scenario::builtin("seeed").unwrap_err();
    assert!(matches!(err, ScenarioError::UnknownPreset { .. }));
    assert_eq!(
        err.to_string(),
        "unknown scenario \"seeed\"; the built-in scenarios are: seed, workshop, tracking, obstacle, car, landmarks, dynamic, pendulum, outliers"
    );
    assert!(builtin_toml("").is_err());
}

// ---------------------------------------------------------------------------------------
// Loop helpers

#[test]
fn steps_limit_rounds_duration_over_dt() {
    let mut s = seed();
    s.duration = 40.04;
    assert_eq!(s.steps_limit(), 400);
    s.duration = 40.06;
    assert_eq!(s.steps_limit(), 401);
    s.dt = 0.0;
    assert_eq!(s.steps_limit(), 0, "no panic on an unvalidated scenario");
}

#[test]
fn goal_reference_is_constant() {
    let s = seed();
    for t in [0.0, 1.0, 39.9, 1e9] {
        assert_eq!(s.reference_at(t), (vec![3.5, 3.5, 0.0], vec![0.0, 0.0]));
    }
}

#[test]
fn line_reference_moves_then_holds() {
    let s = Scenario::builtin("tracking").unwrap();
    assert_eq!(s.reference_at(0.0), (vec![0.0, 1.0, 0.0], vec![0.5, 0.0]));
    for k in 0..240 {
        let t = k as f64 * 0.1;
        let (x, u) = s.reference_at(t);
        assert_eq!(x, [0.5 * t, 1.0, 0.0], "t = {t}");
        assert_eq!(u, [0.5, 0.0]);
    }
    assert_eq!(s.reference_at(24.0), (vec![12.0, 1.0, 0.0], vec![0.0, 0.0]));
    assert_eq!(s.reference_at(30.0), (vec![12.0, 1.0, 0.0], vec![0.0, 0.0]));
    assert_eq!(s.reference_at(-1.0), (vec![0.0, 1.0, 0.0], vec![0.5, 0.0]));
}

#[test]
fn diagonal_line_reference_heads_along_the_line() {
    let mut s = seed();
    s.reference = ReferenceConfig {
        kind: ReferenceKind::Line,
        from: Some(vec![0.5, 0.5]),
        speed: Some(0.2),
    };
    s.validate().unwrap();
    let (x, u) = s.reference_at(5.0);
    let d = 1.0 / 2f64.sqrt();
    assert!((x[0] - (0.5 + d)).abs() < 1e-12 && (x[1] - (0.5 + d)).abs() < 1e-12);
    assert!((x[2] - FRAC_PI_4).abs() < 1e-15);
    assert_eq!(u, [0.2, 0.0]);
    assert_eq!(
        s.reference_at(100.0),
        (s.goal.clone(), s.goal_control.clone())
    );
}

#[test]
fn mhe_weights_follow_the_weighting_rule() {
    let mut s = seed();
    s.noise.sensor_std = Some(vec![0.5, 0.25]);
    s.noise.actuator_std = vec![0.125, 4.0];
    s.estimator.prior_std = vec![2.0, 0.5, 0.125];
    assert_eq!(s.measurement_weight(), [2.0, 4.0]);
    assert_eq!(s.control_noise_weight(), [8.0, 0.25]);
    assert_eq!(s.prior_weight(), [0.5, 2.0, 8.0]);
    s.estimator.weighting = Weighting::InverseCovariance;
    assert_eq!(s.measurement_weight(), [4.0, 16.0]);
    assert_eq!(s.control_noise_weight(), [64.0, 0.0625]);
    assert_eq!(s.prior_weight(), [0.25, 4.0, 64.0]);
}

#[test]
fn seed_weights_are_inverse_std() {
    let s = seed();
    assert_eq!(s.measurement_weight()[0], 1000.0);
    assert_eq!(
        s.measurement_weight()[1],
        1.0 / s.noise.sensor_std.as_ref().unwrap()[1]
    );
}

#[test]
fn bounds_and_noise_source_come_from_the_tables() {
    let s = seed();
    assert!(within(
        &s.mpc.state_lower,
        &s.mpc.state_upper,
        &[4.0, -4.0, 100.0]
    ));
    assert!(!within(
        &s.estimator.state_lower,
        &s.estimator.state_upper,
        &[0.0, 0.0, 2.0]
    ));
    assert!(within(
        &s.mpc.control_lower,
        &s.mpc.control_upper,
        &[0.6, -FRAC_PI_4]
    ));
    let mut a = s.noise_source(3).unwrap();
    let mut b = s.noise_source(3).unwrap();
    assert_eq!(a.sample(7).unwrap(), b.sample(7).unwrap());
}

#[test]
fn optional_fields_take_their_defaults() {
    let text = builtin_toml("seed")
        .unwrap()
        .lines()
        .filter(|l| {
            ![
                "description",
                "integrator",
                "goal_control",
                "terminal_weight",
                "kind",
                "weighting",
                "startup",
                "[reference]",
            ]
            .iter()
            .any(|k| l.starts_with(k))
        })
        .collect::<Vec<_>>()
        .join("\n");
    let s = Scenario::from_toml_str(&text).unwrap();
    let mut want = seed();
    want.description.clear();
    assert_eq!(s, want);
}

#[test]
fn integers_are_accepted_for_floats() {
    let s = Scenario::from_toml_str(&edited(
        "seed",
        "goal = [3.5, 3.5, 0.0]",
        "goal = [3, 3, 0]",
    ))
    .unwrap();
    assert_eq!(s.goal, [3.0, 3.0, 0.0]);
}

// ---------------------------------------------------------------------------------------
// Rejected by the parser: the message names the key and the line

#[test]
fn unknown_field_is_rejected_with_its_name_and_line() {
    let msg = seed_error(
        "horizon = 30                         # N",
        "horizon = 30\nhorizn = 3",
    );
    assert!(msg.contains("unknown field `horizn`"), "{msg}");
    assert!(msg.contains("line"), "{msg}");
    let msg = seed_error("dt = 0.1 ", "dtt = 0.1 ");
    assert!(msg.contains("unknown field `dtt`"), "{msg}");
    let msg = seed_error("[noise]", "[noise]\nbias = 1.0");
    assert!(msg.contains("unknown field `bias`"), "{msg}");
    let msg = seed_error("[noise]", "[nois]");
    assert!(msg.contains("unknown field `nois`"), "{msg}");
}

#[test]
fn wrong_type_is_rejected_with_its_line() {
    let msg = seed_error("dt = 0.1 ", "dt = \"fast\" ");
    assert!(
        msg.contains("invalid type") && msg.contains("dt = \"fast\""),
        "{msg}"
    );
    let msg = seed_error("horizon = 30                         # N", "horizon = 2.5");
    assert!(
        msg.contains("invalid type") && msg.contains("horizon"),
        "{msg}"
    );
    let msg = seed_error("horizon = 30                         # N", "horizon = -3");
    assert!(msg.contains("horizon"), "{msg}");
    let msg = seed_error("goal = [3.5, 3.5, 0.0]", "goal = [3.5, 3.5]");
    assert!(msg.starts_with("goal: has 2 entries, expected 3"), "{msg}");
    let msg = seed_error("integrator = \"euler\"", "integrator = \"rk5\"");
    assert!(
        msg.contains("unknown variant `rk5`") && msg.contains("rk4"),
        "{msg}"
    );
    let msg = seed_error("kind = \"mhe\"", "kind = \"ukf\"");
    assert!(
        msg.contains("unknown variant `ukf`") && msg.contains("ekf"),
        "{msg}"
    );
    let msg = seed_error("weighting = \"inverse_std\"", "weighting = \"std\"");
    assert!(msg.contains("inverse_covariance"), "{msg}");
}

#[test]
fn missing_field_and_bad_toml_are_rejected() {
    let msg = seed_error("goal_tolerance = 0.005", "");
    assert!(msg.contains("missing field `goal_tolerance`"), "{msg}");
    let msg = seed_error("dt = 0.1 ", "dt = = 0.1 ");
    assert!(msg.contains("line"), "{msg}");
    assert!(matches!(
        Scenario::from_toml_str("not toml at all ["),
        Err(ScenarioError::Parse(_))
    ));
    assert!(Scenario::from_toml_str("").is_err());
}

#[test]
fn the_ekf_estimator_is_accepted() {
    let s = Scenario::from_toml_str(&edited("seed", "kind = \"mhe\"", "kind = \"ekf\"")).unwrap();
    assert_eq!(s.estimator.kind, EstimatorKind::Ekf);
}

// ---------------------------------------------------------------------------------------
// Rejected by validation: the message names the field by its TOML path

fn within(lower: &[f64], upper: &[f64], x: &[f64]) -> bool {
    x.iter()
        .zip(lower.iter().zip(upper))
        .all(|(v, (lo, up))| v >= lo && v <= up)
}

mod components;
mod robust;
mod rules;
