//! `estimator.arrival`, `estimator.huber` and the outliers of `[noise]`: defaults, rules,
//! round trip and what the MHE is built with.

use super::{edited, error_of, seed_error};
use crate::mhe::ArrivalCost;
use crate::model::{Discretized, SensorSuite, Unicycle};
use crate::noise::StepNoise;
use crate::ocp::Loss;
use crate::scenario::{arrival_cost, build, ArrivalKind, Scenario, Startup};
use crate::solver::SolverSettings;

const HUBER: &str = "huber = [3.0, 3.0, 3.0, 3.0, 3.0, 3.0]";
const PROBABILITY: &str = "outlier_probability = [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]";
const STD: &str =
    "outlier_std = [0.1, 0.5235987755982988, 0.1, 0.5235987755982988, 0.1, 0.5235987755982988]";

fn outliers() -> Scenario {
    Scenario::builtin("outliers").unwrap()
}

#[test]
fn without_the_new_fields_a_scenario_keeps_todays_arrival_and_losses() {
    let seed = Scenario::builtin("seed").unwrap();
    assert_eq!(seed.estimator.arrival, None);
    assert_eq!(seed.arrival_kind(), ArrivalKind::None);
    assert!(seed.estimator.huber.is_empty());
    assert_eq!(seed.measurement_losses(), [Loss::Quadratic; 2]);
    let workshop = Scenario::builtin("workshop").unwrap();
    assert_eq!(workshop.estimator.startup, Startup::Growing);
    assert_eq!(workshop.arrival_kind(), ArrivalKind::Fixed);
    // Nothing new is printed for them either.
    let text = seed.to_toml_string().unwrap();
    for field in ["arrival", "huber", "outlier_probability", "outlier_std"] {
        assert!(!text.contains(field), "{field} in {text}");
    }
}

#[test]
fn the_outliers_preset_round_trips_with_its_new_fields() {
    let s = outliers();
    assert_eq!(s.arrival_kind(), ArrivalKind::Kalman);
    assert_eq!(s.estimator.huber, [3.0; 6]);
    assert_eq!(s.noise.outlier_probability, [0.05; 6]);
    let text = s.to_toml_string().unwrap();
    assert!(text.contains("arrival = \"kalman\""), "{text}");
    let back = Scenario::from_toml_str(&text).unwrap();
    assert_eq!(back, s);
    assert_eq!(back.to_toml_string().unwrap(), text);
    for word in ["none", "fixed", "filtering", "kalman", "smoothing"] {
        let t = edited(
            "outliers",
            "arrival = \"kalman\"",
            &format!("arrival = \"{word}\""),
        );
        let s = Scenario::from_toml_str(&t).unwrap();
        let back = Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap();
        assert_eq!(back.arrival_kind(), s.arrival_kind());
        assert_eq!(format!("{:?}", s.arrival_kind()).to_lowercase(), word);
    }
}

#[test]
fn the_arrival_word_maps_to_the_library_prior() {
    let (mean, weight) = ([1.0, 2.0, 3.0], [4.0, 100.0, 0.25]);
    assert_eq!(
        arrival_cost(ArrivalKind::None, mean, weight),
        ArrivalCost::None
    );
    assert_eq!(
        arrival_cost(ArrivalKind::Fixed, mean, weight),
        ArrivalCost::Fixed { mean, weight }
    );
    for kind in [ArrivalKind::Filtering, ArrivalKind::Kalman] {
        let (m, p) = match arrival_cost(kind, mean, weight) {
            ArrivalCost::Filtering { mean, covariance } if kind == ArrivalKind::Filtering => {
                (mean, covariance)
            }
            ArrivalCost::Kalman { mean, covariance } if kind == ArrivalKind::Kalman => {
                (mean, covariance)
            }
            other => panic!("{kind:?} gave {other:?}"),
        };
        assert_eq!(m, mean);
        // The weight read as an inverse covariance, off-diagonal zero.
        for i in 0..3 {
            for j in 0..3 {
                let expected = if i == j { 1.0 / weight[i] } else { 0.0 };
                assert_eq!(p[(i, j)], expected);
            }
        }
    }
}

#[test]
fn huber_thresholds_are_in_standard_deviations_under_either_weighting() {
    // inverse_covariance: w = 1/std^2, so delta = c.
    let s = outliers();
    assert_eq!(
        s.measurement_losses(),
        [Loss::PseudoHuber { delta: 3.0 }; 6]
    );
    // inverse_std: w = 1/std, so delta = c sqrt(std); an infinite c keeps a channel
    // quadratic.
    let t = edited(
        "outliers",
        "weighting = \"inverse_covariance\"",
        "weighting = \"inverse_std\"",
    )
    .replace(HUBER, "huber = [2.0, inf, 3.0, 3.0, 3.0, 3.0]");
    let s = Scenario::from_toml_str(&t).unwrap();
    let losses = s.measurement_losses();
    let Loss::PseudoHuber { delta } = losses[0] else {
        panic!("{losses:?}")
    };
    assert!((delta - 2.0 * 0.001f64.sqrt()).abs() < 1e-15, "{delta}");
    assert_eq!(losses[1], Loss::Quadratic);
    // Where the loss bends: at c std the weighted squared residual is delta^2.
    let z = s.measurement_weight()[0] * (2.0 * 0.001f64).powi(2);
    assert!((z - delta * delta).abs() < 1e-15);
}

#[test]
fn the_mhe_is_built_with_the_scenarios_arrival_and_losses() {
    let s = outliers();
    let model = Discretized::new(Unicycle, s.dt, s.integrator);
    let m =
        build::mhe::<_, 3, 2>(model, build::sensors(&s), &s, SolverSettings::default()).unwrap();
    let p = m.mhe().arrival_covariance().expect("a propagated prior");
    assert!((p[(0, 0)] - 0.01).abs() < 1e-15, "{p}");
    assert_eq!(p[(2, 1)], 0.0);
    assert_eq!(m.mhe().problem().losses(), s.measurement_losses());
    // The seed: no arrival cost, quadratic losses.
    let seed = Scenario::builtin("seed").unwrap();
    let sensors: SensorSuite = build::sensors(&seed);
    let model = Discretized::new(Unicycle, seed.dt, seed.integrator);
    let m = build::mhe::<_, 3, 2>(model, sensors, &seed, SolverSettings::default()).unwrap();
    assert!(m.mhe().arrival_covariance().is_none());
    assert_eq!(m.mhe().problem().losses(), [Loss::Quadratic; 2]);
}

#[test]
fn bad_arrival_huber_and_outlier_fields_are_named() {
    let e = error_of("outliers", "arrival = \"kalman\"", "arrival = \"smooth\"");
    assert!(e.contains("estimator.arrival"), "{e}");
    assert!(e.contains("smooth"), "{e}");
    for (to, field, reason) in [
        (
            "huber = [3.0]",
            "estimator.huber",
            "has 1 entries, expected 6",
        ),
        (
            "huber = [3.0, 0.0, 3, 3, 3, 3]",
            "estimator.huber[1]",
            "must be positive",
        ),
        (
            "huber = [-1.0, 3, 3, 3, 3, 3]",
            "estimator.huber[0]",
            "got -1",
        ),
        (
            "huber = [nan, 3, 3, 3, 3, 3]",
            "estimator.huber[0]",
            "got NaN",
        ),
    ] {
        let e = error_of("outliers", HUBER, to);
        assert!(e.starts_with(field), "{to}: {e}");
        assert!(e.contains(reason), "{to}: {e}");
    }
    let p = PROBABILITY;
    for (to, field, reason) in [
        (
            "outlier_probability = [0.05, 1.5, 0, 0, 0, 0]",
            "noise.outlier_probability[1]",
            "must be in [0, 1], got 1.5",
        ),
        (
            "outlier_probability = [-0.1, 0, 0, 0, 0, 0]",
            "noise.outlier_probability[0]",
            "got -0.1",
        ),
        (
            "outlier_probability = [nan, 0, 0, 0, 0, 0]",
            "noise.outlier_probability[0]",
            "got NaN",
        ),
        (
            "outlier_probability = [0.05, 0.05, 0.05]",
            "noise.outlier_probability",
            "has 3 entries, expected 6",
        ),
        ("", "noise.outlier_probability", "missing"),
    ] {
        let e = error_of("outliers", p, to);
        assert!(e.starts_with(field), "{to}: {e}");
        assert!(e.contains(reason), "{to}: {e}");
    }
    let e = error_of("outliers", STD, "outlier_std = [0.1, -0.5, 0, 0, 0, 0]");
    assert!(e.starts_with("noise.outlier_std[1]"), "{e}");
    assert!(e.contains("must not be negative, got -0.5"), "{e}");
    let e = error_of("outliers", STD, "");
    assert!(e.starts_with("noise.outlier_std: missing"), "{e}");
    // The seed takes the fields too.
    let e = seed_error(
        "sensor_std = [0.001, 0.02617993877991494]",
        "sensor_std = [0.001, 0.02617993877991494]\noutlier_probability = [0.5, 0.5]",
    );
    assert!(e.starts_with("noise.outlier_std: missing"), "{e}");
}

#[test]
fn outliers_leave_the_actuators_alone_and_touch_only_the_drawn_steps() {
    let with = outliers();
    let mut without = outliers();
    without.noise.outlier_probability.clear();
    without.noise.outlier_std.clear();
    without.validate().unwrap();
    let (mut a, mut b) = (
        with.noise_source(5).unwrap(),
        without.noise_source(5).unwrap(),
    );
    let mut hits = 0;
    for k in 0..400 {
        let (x, y): (StepNoise, StepNoise) = (a.sample(k).unwrap(), b.sample(k).unwrap());
        assert_eq!(x.actuator, y.actuator);
        for (i, (&xi, &yi)) in x.sensor.iter().zip(&y.sensor).enumerate() {
            if xi != yi {
                hits += 1;
                // An outlier is large against the ordinary noise.
                assert!((xi - yi).abs() > with.sensor_std()[i] * 0.01, "{k} {i}");
            }
        }
    }
    // 2400 channel-steps at p = 0.05: 120 expected, binomial std 10.7.
    assert!((66..=174).contains(&hits), "{hits}");
}
