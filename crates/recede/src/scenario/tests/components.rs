//! `[model]`, `[[sensors]]`, and vectors checked against the model's dimensions.

use super::*;
use crate::model::Measurement;

const SENSORS: &str = r#"
[[sensors]]
kind = "range_bearing"
landmarks = [[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]]
std = [0.001, 0.02617993877991494]

[[sensors]]
kind = "position"
std = [0.05, 0.05]

[[sensors]]
kind = "heading"
std = 0.01
"#;

/// The seed with `[[sensors]]` appended and its `noise.sensor_std` line removed.
fn seed_with_sensors(sensors: &str) -> String {
    let text = edited("seed", "sensor_std = [0.001, 0.02617993877991494]", "");
    format!("{text}\n{sensors}")
}

#[test]
fn a_file_without_model_and_sensors_is_the_seed() {
    let s = seed();
    assert_eq!(s.model, ModelConfig::Unicycle);
    assert!(s.sensors.is_empty());
    assert_eq!(
        s.sensor_list(),
        [SensorConfig::RangeBearing {
            landmarks: vec![vec![0.0, 0.0]],
            std: vec![0.001, 0.02617993877991494],
        }]
    );
    let info = s.model_info();
    assert_eq!(info.states, ["px", "py", "theta"]);
    assert_eq!(info.controls, ["v", "omega"]);
    // The model table may be written out and means the same.
    let text = edited("seed", "[mpc]", "[model]\nkind = \"unicycle\"\n\n[mpc]");
    assert_eq!(Scenario::from_toml_str(&text).unwrap(), s);
    // The default model and sensors are not written out.
    let toml = s.to_toml_string().unwrap();
    assert!(
        !toml.contains("[model]") && !toml.contains("[[sensors]]"),
        "{toml}"
    );
}

#[test]
fn a_sensor_list_builds_a_suite_with_every_output() {
    let s = Scenario::from_toml_str(&seed_with_sensors(SENSORS)).unwrap();
    assert_eq!(s.sensors.len(), 3);
    let suite = build::sensors(&s);
    assert_eq!(Measurement::<3>::outputs(&suite), 6 + 2 + 1);
    assert_eq!(
        Measurement::<3>::output_names(&suite),
        [
            "range_0",
            "bearing_0",
            "range_1",
            "bearing_1",
            "range_2",
            "bearing_2",
            "pos_x",
            "pos_y",
            "heading"
        ]
    );
    let std = s.sensor_std();
    assert_eq!(std.len(), 9);
    assert_eq!(&std[6..], &[0.05, 0.05, 0.01]);
    assert_eq!(s.measurement_weight()[8], 100.0);
    // Round trip through TOML.
    let back = Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, s);
}

#[test]
fn a_landmark_run_reaches_the_goal_and_names_its_columns() {
    let s = Scenario::from_toml_str(&seed_with_sensors(SENSORS)).unwrap();
    let sim = build(&s, &crate::sim::LoopSettings::default()).unwrap();
    let channels = sim.noise_channels();
    assert_eq!(channels.actuator, ["dv", "domega"]);
    assert_eq!(channels.sensor[..2], ["dr_0", "dalpha_0"]);
    assert_eq!(channels.sensor[6..], ["dpos_x", "dpos_y", "dheading"]);
    let mut noise = s.noise_source(0).unwrap();
    let out = sim.run(&mut noise).unwrap();
    assert!(out.summary.reached_goal, "{:?}", out.summary);
    assert!(out.steps.iter().all(|st| st.measurement.len() == 9));
    let columns = out.names.step_columns();
    assert!(columns.contains(&"bearing_2_meas".to_string()));
    assert!(columns.contains(&"heading_clean".to_string()));
    assert_eq!(out.noise[0].sensor.len(), 9);
}

#[test]
fn sensor_tables_are_checked() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "[[sensors]]\nkind = \"range_bearing\"\nlandmarks = []\nstd = [0.1, 0.1]\n",
            "sensors[0].landmarks",
            "at least one landmark",
        ),
        (
            "[[sensors]]\nkind = \"range_bearing\"\nlandmarks = [[1.0, 2.0, 3.0]]\nstd = [0.1, 0.1]\n",
            "sensors[0].landmarks[0]",
            "has 3 entries, expected 2",
        ),
        (
            "[[sensors]]\nkind = \"range_bearing\"\nstd = [0.1]\n",
            "sensors[0].std",
            "has 1 entries, expected 2 ([range, bearing])",
        ),
        (
            "[[sensors]]\nkind = \"position\"\nstd = [0.1, -0.1]\n",
            "sensors[0].std[1]",
            "must be positive, got -0.1",
        ),
        (
            "[[sensors]]\nkind = \"heading\"\nstd = 0.0\n",
            "sensors[0].std",
            "must be positive, got 0",
        ),
        (
            "[[sensors]]\nkind = \"heading\"\nstd = 1e200\n",
            "sensors[0].std",
            "is too large",
        ),
    ];
    for (table, field, reason) in cases {
        let err = Scenario::from_toml_str(&seed_with_sensors(table)).unwrap_err();
        assert_eq!(err.field(), Some(*field), "{err}");
        assert!(err.to_string().contains(reason), "{err}");
    }
    // An unknown kind and an unknown key are parse errors that name them.
    let err = Scenario::from_toml_str(&seed_with_sensors("[[sensors]]\nkind = \"lidar\"\n"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("lidar"), "{err}");
    let err = Scenario::from_toml_str(&seed_with_sensors(
        "[[sensors]]\nkind = \"heading\"\nstd = 0.1\nbias = 0.2\n",
    ))
    .unwrap_err()
    .to_string();
    assert!(err.contains("bias"), "{err}");
    // noise.sensor_std belongs to the seed's default sensor only.
    let text = format!("{}\n{SENSORS}", builtin_toml("seed").unwrap());
    let err = Scenario::from_toml_str(&text).unwrap_err();
    assert_eq!(err.field(), Some("noise.sensor_std"), "{err}");
    let err = Scenario::from_toml_str(&seed_with_sensors("")).unwrap_err();
    assert_eq!(err.field(), Some("noise.sensor_std"), "{err}");
    assert!(err.to_string().contains("missing"), "{err}");
}

#[test]
fn vectors_longer_or_shorter_than_the_model_are_rejected_naming_the_field() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "start = [0.0, 0.0, 0.0]",
            "start = [0.0, 0.0, 0.0, 0.0]",
            "start: has 4 entries, expected 3 (one per state of the unicycle: px, py, theta)",
        ),
        (
            "state_weight = [1.0, 5.0, 0.5]",
            "state_weight = [1.0, 5.0, 0.5, -7.0]",
            "mpc.state_weight: has 4 entries, expected 3",
        ),
        (
            "control_weight = [0.05, 0.05]",
            "control_weight = [0.05]",
            "mpc.control_weight: has 1 entries, expected 2 (one per control of the unicycle: \
             v, omega)",
        ),
        (
            "sensor_std = [0.001, 0.02617993877991494]",
            "sensor_std = [0.001, 0.02617993877991494, nan]",
            "noise.sensor_std: has 3 entries, expected 2",
        ),
        (
            "actuator_std = [0.001, 0.02617993877991494]",
            "actuator_std = [0.001, 0.02617993877991494, 0.1]",
            "noise.actuator_std: has 3 entries, expected 2",
        ),
        (
            "prior_std = [0.1, 0.1, 0.1]",
            "prior_std = [0.1, 0.1]",
            "estimator.prior_std: has 2 entries, expected 3",
        ),
        (
            "state_upper = [4.0, 4.0, inf]",
            "state_upper = [4.0, 4.0, inf, 1.0]",
            "mpc.state_upper: has 4 entries, expected 3",
        ),
    ];
    for (from, to, want) in cases {
        let msg = seed_error(from, to);
        assert!(msg.starts_with(want), "{msg}");
    }
    let msg = error_of("tracking", "from = [0.0, 1.0]", "from = [0.0, 1.0, 2.0]");
    assert!(
        msg.starts_with("reference.from: has 3 entries, expected 2"),
        "{msg}"
    );
}

#[test]
fn a_huge_prior_std_is_caught_by_validation_naming_the_users_field() {
    // The EKF squares it: a variance that overflows is the user's prior_std, found by the
    // same validation `check` and `run` share.
    let text = edited("seed", "kind = \"mhe\"", "kind = \"ekf\"").replacen(
        "prior_std = [0.1, 0.1, 0.1]",
        "prior_std = [1e200, 0.1, 0.1]",
        1,
    );
    let err = Scenario::from_toml_str(&text).unwrap_err();
    assert_eq!(
        err.to_string(),
        "estimator.prior_std[0]: is too large: its variance std^2 = inf overflows, got 1e200"
    );
}
