use super::*;
use std::f64::consts::PI;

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
    s.mpc.state_weight = vec![1.0, 0.0, 0.0];
    s.validate().unwrap();
    s.mpc.state_weight = vec![1.0, -5.0, 0.5];
    assert_eq!(
        invalid(&s),
        (
            "mpc.state_weight[1]".into(),
            "mpc.state_weight[1]: must not be negative, got -5".into()
        )
    );
    s.mpc.state_weight = vec![0.0; 3];
    assert_eq!(invalid(&s).0, "mpc.state_weight");
    s.mpc.terminal_weight = vec![10.0, 10.0, 0.0];
    s.validate().unwrap();
    s.mpc.terminal_weight = vec![10.0, -1.0, 0.0];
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
    s.noise.sensor_std.as_mut().unwrap()[1] = 1e-200;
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
        ("noise.sensor_std[1]", |s| {
            s.noise.sensor_std.as_mut().unwrap()[1] = f64::NAN
        }),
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
    s.goal_control = vec![0.7, 0.0];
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
        s.start = vec![finite(), finite(), finite()];
        s.goal_control = vec![finite(), finite()];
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
    assert!(
        err.to_string()
            .contains("has 2 entries, expected 3 (one per state of the unicycle"),
        "{err}"
    );
}
