use super::*;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// The preset `name`'s text with the one occurrence of `from` replaced by `to`.
fn edited(name: &str, from: &str, to: &str) -> String {
    let text = builtin_toml(name).unwrap();
    assert_eq!(
        text.matches(from).count(),
        1,
        "{from:?} must occur once in {name}"
    );
    text.replacen(from, to, 1)
}

/// The error message of the preset `name` edited so.
fn error_of(name: &str, from: &str, to: &str) -> String {
    match Scenario::from_toml_str(&edited(name, from, to)) {
        Ok(_) => panic!("{name} with {to:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

fn seed_error(from: &str, to: &str) -> String {
    error_of("seed", from, to)
}

/// A validation error's (field, message).
fn invalid(s: &Scenario) -> (String, String) {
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
        ["seed", "workshop", "tracking", "obstacle"]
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
    s.mpc.state_weight = [1e-300, 5e-324, 1.7976931348623157e308];
    s.mpc.control_weight = [f64::MIN_POSITIVE, 1.0 / 3.0];
    s.start = [-0.0, 1e-7, -PI / 3.0];
    s.goal = [3.5000000000000004, 3.4999999999999996, 0.1];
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
    assert_eq!(s.estimator.control_bounds(), s.mpc.control_bounds());
    let deg = PI / 180.0;
    for (got, want) in s.noise.actuator_std.iter().zip([0.001, 1.5 * deg]) {
        assert!((got - want).abs() < 1e-17);
    }
    assert_eq!(s.noise.sensor_std, s.noise.actuator_std);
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
    assert_eq!((w.start, w.goal), ([0.1, 0.1, 0.0], [1.5, 1.5, 0.0]));
    assert_eq!(w.goal_tolerance, 0.05);
    assert_eq!(w.mpc.state_lower[..2], [-2.0, -2.0]);
    // The heading is free and the start-up honest (with its arrival cost): with the seed's
    // +-pi/2 bound and no arrival cost the heading estimate is lost once the robot stops.
    assert_eq!(w.estimator.state_upper, [2.0, 2.0, f64::INFINITY]);
    assert_eq!(w.estimator.startup, Startup::Growing);
    assert_eq!(w.estimator.weighting, Weighting::InverseCovariance);
    assert!(close(w.noise.actuator_std[1], 2.0 * deg) && w.noise.actuator_std[0] == 0.005);
    assert!(close(w.noise.sensor_std[1], 2.0 * deg) && w.noise.sensor_std[0] == 0.1);

    let t = Scenario::builtin("tracking").unwrap();
    assert_eq!((t.dt, t.mpc.horizon, t.estimator.horizon), (0.1, 50, 50));
    assert_eq!(t.mpc.state_weight, [1.0, 5.0, 0.75]);
    assert_eq!(t.mpc.control_weight, [0.05, 0.05]);
    assert_eq!((t.start, t.goal), ([0.5, 0.5, 0.0], [12.0, 1.0, 0.0]));
    assert_eq!(t.goal_tolerance, 0.5);
    assert_eq!(t.mpc.state_lower[..2], [-20.0, -2.0]);
    assert_eq!(t.mpc.state_upper[..2], [20.0, 2.0]);
    for std in [t.noise.actuator_std, t.noise.sensor_std] {
        assert!(std[0] == 0.001 && close(std[1], 0.2 * deg));
    }

    let o = Scenario::builtin("obstacle").unwrap();
    assert_eq!((o.dt, o.mpc.horizon, o.estimator.horizon), (0.2, 14, 6));
    assert_eq!((o.start, o.goal), ([0.0; 3], [1.5, 1.5, 0.0]));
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
        "unknown scenario \"seeed\"; the built-in scenarios are: seed, workshop, tracking, obstacle"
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
        assert_eq!(s.reference_at(t), ([3.5, 3.5, 0.0], [0.0, 0.0]));
    }
}

#[test]
fn line_reference_moves_then_holds() {
    let s = Scenario::builtin("tracking").unwrap();
    assert_eq!(s.reference_at(0.0), ([0.0, 1.0, 0.0], [0.5, 0.0]));
    for k in 0..240 {
        let t = k as f64 * 0.1;
        let (x, u) = s.reference_at(t);
        assert_eq!(x, [0.5 * t, 1.0, 0.0], "t = {t}");
        assert_eq!(u, [0.5, 0.0]);
    }
    assert_eq!(s.reference_at(24.0), ([12.0, 1.0, 0.0], [0.0, 0.0]));
    assert_eq!(s.reference_at(30.0), ([12.0, 1.0, 0.0], [0.0, 0.0]));
    assert_eq!(s.reference_at(-1.0), ([0.0, 1.0, 0.0], [0.5, 0.0]));
}

#[test]
fn diagonal_line_reference_heads_along_the_line() {
    let mut s = seed();
    s.reference = ReferenceConfig {
        kind: ReferenceKind::Line,
        from: Some([0.5, 0.5]),
        speed: Some(0.2),
    };
    s.validate().unwrap();
    let (x, u) = s.reference_at(5.0);
    let d = 1.0 / 2f64.sqrt();
    assert!((x[0] - (0.5 + d)).abs() < 1e-12 && (x[1] - (0.5 + d)).abs() < 1e-12);
    assert!((x[2] - FRAC_PI_4).abs() < 1e-15);
    assert_eq!(u, [0.2, 0.0]);
    assert_eq!(s.reference_at(100.0), (s.goal, s.goal_control));
}

#[test]
fn mhe_weights_follow_the_weighting_rule() {
    let mut s = seed();
    s.noise.sensor_std = [0.5, 0.25];
    s.noise.actuator_std = [0.125, 4.0];
    s.estimator.prior_std = [2.0, 0.5, 0.125];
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
    assert_eq!(s.measurement_weight()[1], 1.0 / s.noise.sensor_std[1]);
}

#[test]
fn bounds_and_noise_source_come_from_the_tables() {
    let s = seed();
    assert!(s.mpc.state_bounds().contains(&[4.0, -4.0, 100.0]));
    assert!(!s.estimator.state_bounds().contains(&[0.0, 0.0, 2.0]));
    assert!(s.mpc.control_bounds().contains(&[0.6, -FRAC_PI_4]));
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
    assert!(msg.contains("goal") && msg.contains("length"), "{msg}");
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

#[test]
fn negative_or_zero_control_weight_is_rejected() {
    assert_eq!(
        seed_error(
            "control_weight = [0.05, 0.05]",
            "control_weight = [0.05, -0.05]"
        ),
        "mpc.control_weight[1]: must be positive, got -0.05"
    );
    assert_eq!(
        seed_error(
            "control_weight = [0.05, 0.05]",
            "control_weight = [0, 0.05]"
        ),
        "mpc.control_weight[0]: must be positive, got 0"
    );
}

#[test]
fn state_weights_may_be_zero_but_not_negative_or_all_zero() {
    let mut s = seed();
    s.mpc.state_weight = [1.0, 0.0, 0.0];
    s.validate().unwrap();
    s.mpc.state_weight = [1.0, -5.0, 0.5];
    assert_eq!(
        invalid(&s),
        (
            "mpc.state_weight[1]".into(),
            "mpc.state_weight[1]: must not be negative, got -5".into()
        )
    );
    s.mpc.state_weight = [0.0; 3];
    assert_eq!(invalid(&s).0, "mpc.state_weight");
    s.mpc.terminal_weight = [10.0, 10.0, 0.0];
    s.validate().unwrap();
    s.mpc.terminal_weight = [10.0, -1.0, 0.0];
    assert_eq!(invalid(&s).0, "mpc.terminal_weight[1]");
}

#[test]
fn zero_or_negative_noise_std_is_rejected() {
    assert_eq!(
        seed_error(
            "sensor_std = [0.001, 0.02617993877991494]",
            "sensor_std = [0.0, 0.02617993877991494]"
        ),
        "noise.sensor_std[0]: must be positive, got 0"
    );
    let mut s = seed();
    s.noise.actuator_std[1] = -0.1;
    assert_eq!(
        invalid(&s).1,
        "noise.actuator_std[1]: must be positive, got -0.1"
    );
    s = seed();
    s.estimator.prior_std[2] = 0.0;
    assert_eq!(invalid(&s).0, "estimator.prior_std[2]");
}

#[test]
fn a_std_whose_weight_overflows_is_rejected() {
    let mut s = seed();
    s.noise.sensor_std[1] = 1e-200;
    s.validate().unwrap(); // 1/std = 1e200 is finite
    s.estimator.weighting = Weighting::InverseCovariance;
    let (field, msg) = invalid(&s);
    assert_eq!(field, "noise.sensor_std[1]");
    assert!(msg.contains("1/std^2 = inf overflows"), "{msg}");
}

#[test]
fn non_positive_times_and_tolerances_are_rejected() {
    assert_eq!(
        seed_error("dt = 0.1 ", "dt = 0.0 "),
        "dt: must be positive, got 0"
    );
    assert_eq!(
        seed_error("dt = 0.1 ", "dt = -0.1 "),
        "dt: must be positive, got -0.1"
    );
    assert_eq!(
        seed_error("duration = 40.0", "duration = 0.0"),
        "duration: must be positive, got 0"
    );
    assert_eq!(
        seed_error("goal_tolerance = 0.005", "goal_tolerance = -0.005"),
        "goal_tolerance: must be positive, got -0.005"
    );
    assert_eq!(
        seed_error("robot_diameter = 0.3", "robot_diameter = 0"),
        "robot_diameter: must be positive, got 0"
    );
}

#[test]
fn durations_giving_no_step_or_too_many_are_rejected() {
    let msg = seed_error("duration = 40.0", "duration = 0.04");
    assert_eq!(
        msg,
        "duration: must be at least one sample time dt = 0.1, got 0.04"
    );
    let msg = seed_error("duration = 40.0", "duration = 1e9");
    assert!(
        msg.starts_with("duration: gives 10000000000 steps"),
        "{msg}"
    );
    let msg = seed_error("dt = 0.1 ", "dt = 1e-300 ");
    assert!(msg.starts_with("duration: gives"), "{msg}");
}

#[test]
fn horizon_zero_or_huge_is_rejected() {
    assert_eq!(
        seed_error("horizon = 30                         # N", "horizon = 0"),
        "mpc.horizon: must be at least 1, got 0"
    );
    assert_eq!(
        seed_error(
            "horizon = 30                  # N_MHE: N_MHE + 1 measurements, N_MHE controls",
            "horizon = 0"
        ),
        "estimator.horizon: must be at least 1, got 0"
    );
    let mut s = seed();
    s.mpc.horizon = 1;
    s.estimator.horizon = 1;
    s.validate().unwrap();
    s.mpc.horizon = MAX_HORIZON + 1;
    assert_eq!(
        invalid(&s).1,
        format!(
            "mpc.horizon: must be at most {MAX_HORIZON}, got {}",
            MAX_HORIZON + 1
        )
    );
}

#[test]
fn bounds_with_lower_above_upper_are_rejected() {
    assert_eq!(
        seed_error(
            "control_lower = [-0.6, -0.7853981633974483]  # v in [-0.6, 0.6] m/s, omega in [-pi/4, pi/4] rad/s",
            "control_lower = [0.7, -0.7853981633974483]"
        ),
        "mpc.control_lower[0]: must be below mpc.control_upper[0] = 0.6, got 0.7"
    );
    let mut s = seed();
    s.estimator.state_lower[1] = 4.0;
    assert_eq!(
        invalid(&s).1,
        "estimator.state_lower[1]: must be below estimator.state_upper[1] = 4, got 4"
    );
    s = seed();
    s.mpc.state_lower[2] = f64::INFINITY;
    assert_eq!(
        invalid(&s).1,
        "mpc.state_lower[2]: a lower bound cannot be inf (use -inf for none)"
    );
    s = seed();
    s.estimator.control_upper[1] = f64::NEG_INFINITY;
    assert_eq!(invalid(&s).0, "estimator.control_upper[1]");
}

#[test]
fn nan_anywhere_is_rejected() {
    assert_eq!(
        seed_error("start = [0.0, 0.0, 0.0]", "start = [0.0, nan, 0.0]"),
        "start[1]: must be a number, got nan"
    );
    assert_eq!(
        seed_error(
            "state_upper = [4.0, 4.0, inf]",
            "state_upper = [4.0, 4.0, nan]"
        ),
        "mpc.state_upper[2]: must be a number (a bound may be -inf or inf), got nan"
    );
    type Edit = fn(&mut Scenario);
    let fields: [(&str, Edit); 8] = [
        ("dt", |s| s.dt = f64::NAN),
        ("goal[2]", |s| s.goal[2] = f64::NAN),
        ("goal_control[0]", |s| s.goal_control[0] = f64::NAN),
        ("mpc.state_weight[0]", |s| s.mpc.state_weight[0] = f64::NAN),
        ("mpc.terminal_weight[2]", |s| {
            s.mpc.terminal_weight[2] = f64::NAN
        }),
        ("noise.sensor_std[1]", |s| s.noise.sensor_std[1] = f64::NAN),
        ("estimator.state_lower[0]", |s| {
            s.estimator.state_lower[0] = f64::NAN
        }),
        ("goal_tolerance", |s| s.goal_tolerance = f64::NAN),
    ];
    for (field, edit) in fields {
        let mut s = seed();
        edit(&mut s);
        assert_eq!(invalid(&s).0, field);
    }
}

#[test]
fn infinity_outside_bounds_is_rejected() {
    assert_eq!(
        seed_error("goal = [3.5, 3.5, 0.0]", "goal = [inf, 3.5, 0.0]"),
        "goal[0]: must be finite, got inf"
    );
    assert_eq!(
        seed_error(
            "control_weight = [0.05, 0.05]",
            "control_weight = [inf, 0.05]"
        ),
        "mpc.control_weight[0]: must be finite, got inf"
    );
    assert_eq!(
        seed_error("duration = 40.0", "duration = inf"),
        "duration: must be finite, got inf"
    );
    let mut s = seed();
    s.noise.actuator_std[0] = f64::INFINITY;
    assert_eq!(invalid(&s).0, "noise.actuator_std[0]");
}

#[test]
fn start_or_goal_outside_the_mpc_bounds_is_rejected() {
    assert_eq!(
        seed_error("start = [0.0, 0.0, 0.0]", "start = [5.0, 0.0, 0.0]"),
        "start[0]: 5 is outside [-4, 4] (mpc.state_lower[0] .. mpc.state_upper[0])"
    );
    let mut s = seed();
    s.goal[1] = -4.5;
    assert_eq!(
        invalid(&s).1,
        "goal[1]: -4.5 is outside [-4, 4] (mpc.state_lower[1] .. mpc.state_upper[1])"
    );
    s = seed();
    s.goal_control = [0.7, 0.0];
    assert_eq!(invalid(&s).0, "goal_control[0]");
}

#[test]
fn start_or_goal_outside_the_estimator_bounds_is_rejected_after_wrapping() {
    let mut s = seed();
    s.estimator.state_upper[0] = 3.0;
    assert_eq!(
        invalid(&s).1,
        "goal[0]: 3.5 is outside [-4, 3] (estimator.state_lower[0] .. estimator.state_upper[0])"
    );
    // theta = 2 pi + 0.1 is 0.1 to the estimator: accepted.
    s = seed();
    s.start[2] = 2.0 * PI + 0.1;
    s.validate().unwrap();
    s.start[2] = 2.0;
    let (field, msg) = invalid(&s);
    assert_eq!(field, "start[2]");
    assert!(
        msg.starts_with("start[2]: 2 is outside [-1.5707963267948966"),
        "{msg}"
    );
    s.start[2] = 2.0 * PI + 2.0;
    let msg = invalid(&s).1;
    assert!(
        msg.contains("(wrapped: 2.0000000000000004)") || msg.contains("(wrapped: 2)"),
        "{msg}"
    );
}

#[test]
fn obstacle_with_non_positive_diameter_is_rejected() {
    assert_eq!(
        error_of("obstacle", "\ndiameter = 0.3 ", "\ndiameter = 0.0 "),
        "obstacles[0].diameter: must be positive, got 0"
    );
    let mut s = Scenario::builtin("obstacle").unwrap();
    s.obstacles[0].diameter = -1.0;
    assert_eq!(invalid(&s).0, "obstacles[0].diameter");
    s.obstacles[0].diameter = 0.3;
    s.obstacles[0].y = f64::NAN;
    assert_eq!(invalid(&s).0, "obstacles[0].y");
}

#[test]
fn start_or_goal_inside_an_obstacle_is_rejected() {
    let msg = error_of(
        "obstacle",
        "x = 0.5                  # centre, m\ny = 0.5",
        "x = 0.1\ny = 0.1",
    );
    assert!(
        msg.starts_with("start: the robot at (0, 0) overlaps obstacles[0] at (0.1, 0.1)"),
        "{msg}"
    );
    assert!(
        msg.contains("clearance (robot_diameter + diameter) / 2 = 0.3"),
        "{msg}"
    );
    let mut s = Scenario::builtin("obstacle").unwrap();
    s.obstacles.push(Obstacle {
        x: 1.4,
        y: 1.6,
        diameter: 0.1,
    });
    let (field, msg) = invalid(&s);
    assert_eq!(field, "goal");
    assert!(msg.contains("overlaps obstacles[1]"), "{msg}");
    // Touching is allowed: the constraint is dist >= clearance.
    s.obstacles[1] = Obstacle {
        x: 1.5,
        y: 1.0,
        diameter: 0.7,
    };
    s.validate().unwrap();
}

#[test]
fn reference_table_is_checked() {
    let line = "from = [0.0, 1.0]        # [px, py] at t = 0";
    let msg = error_of("tracking", line, "");
    assert_eq!(
        msg,
        "reference.from: missing: reference.kind = \"line\" needs the line's start [px, py]"
    );
    let msg = error_of("tracking", "speed = 0.5 ", "speed = 0.0 ");
    assert_eq!(msg, "reference.speed: must be positive, got 0");
    let msg = error_of("tracking", "speed = 0.5 ", "speed = 0.8 ");
    assert_eq!(
        msg,
        "reference.speed: 0.8 is outside [-0.6, 0.6] (mpc.control_lower[0] .. mpc.control_upper[0])"
    );
    let msg = error_of("tracking", line, "from = [12.0, 1.0]");
    assert!(
        msg.starts_with("reference.from: must differ from the goal position"),
        "{msg}"
    );
    let msg = error_of("tracking", line, "from = [0.0, 3.0]");
    assert!(
        msg.starts_with("reference.from[1]: 3 is outside [-2, 2]"),
        "{msg}"
    );
    let msg = seed_error("kind = \"goal\" ", "kind = \"goal\"\nspeed = 1.0");
    assert_eq!(
        msg,
        "reference.speed: only allowed with reference.kind = \"line\""
    );
    let msg = seed_error("kind = \"goal\" ", "kind = \"circle\"");
    assert!(msg.contains("unknown variant `circle`"), "{msg}");
    let msg = seed_error("kind = \"goal\" ", "kind = \"goal\"\nradius = 1.0");
    assert!(msg.contains("unknown field `radius`"), "{msg}");
}

#[test]
fn bad_names_are_rejected() {
    for bad in ["", "../up", "a b", ".hidden", "x/y"] {
        let mut s = seed();
        s.name = bad.into();
        assert_eq!(invalid(&s).0, "name", "{bad:?}");
    }
    let mut s = seed();
    s.name = "my-run_2.v1".into();
    s.validate().unwrap();
}

#[test]
fn from_file_names_the_file() {
    let dir = std::env::temp_dir().join(format!("recede-scenario-unit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(
        &path,
        edited(
            "seed",
            "control_weight = [0.05, 0.05]",
            "control_weight = [0.05, -0.05]",
        ),
    )
    .unwrap();
    let err = Scenario::from_file(&path).unwrap_err();
    assert_eq!(err.field(), Some("mpc.control_weight[1]"));
    assert_eq!(
        err.to_string(),
        format!(
            "{}: mpc.control_weight[1]: must be positive, got -0.05",
            path.display()
        )
    );
    let good = dir.join("good.toml");
    std::fs::write(&good, builtin_toml("workshop").unwrap()).unwrap();
    assert_eq!(
        Scenario::from_file(&good).unwrap(),
        Scenario::builtin("workshop").unwrap()
    );
    let err = Scenario::from_file(dir.join("missing.toml")).unwrap_err();
    assert!(matches!(err, ScenarioError::Io { .. }));
    assert!(err.to_string().contains("missing.toml"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn random_bit_patterns_round_trip_through_toml() {
    use rand_chacha::rand_core::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    let mut s = seed();
    for _ in 0..2000 {
        let mut finite = || loop {
            let v = f64::from_bits(rng.next_u64());
            if v.is_finite() {
                break v;
            }
        };
        s.start = [finite(), finite(), finite()];
        s.goal_control = [finite(), finite()];
        s.mpc.state_lower[2] = finite();
        let text = s.to_toml_string().unwrap();
        let back: Scenario = toml::from_str(&text).unwrap();
        for (a, b) in s
            .start
            .iter()
            .chain(&s.goal_control)
            .zip(back.start.iter().chain(&back.goal_control))
        {
            assert_eq!(a.to_bits(), b.to_bits(), "{a:e}");
        }
        assert_eq!(
            back.mpc.state_lower[2].to_bits(),
            s.mpc.state_lower[2].to_bits()
        );
    }
}

#[test]
fn parse_errors_name_the_toml_path_of_the_value() {
    let text = builtin_toml("seed").unwrap();
    let bad = text.replacen("horizon = 30", "horizon = \"30\"", 1);
    let err = Scenario::from_toml_str(&bad).unwrap_err();
    assert_eq!(err.field(), Some("mpc.horizon"), "{err}");
    assert!(err.to_string().starts_with("mpc.horizon: "), "{err}");
    assert!(err.to_string().contains("expected usize"), "{err}");

    let bad = text.replacen("goal = [3.5, 3.5, 0.0]", "goal = [3.5, 3.5]", 1);
    let err = Scenario::from_toml_str(&bad).unwrap_err();
    assert_eq!(err.field(), Some("goal"), "{err}");
    assert!(err.to_string().contains("length 3"), "{err}");
}
