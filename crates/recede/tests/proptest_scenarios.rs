//! Property tests: random valid scenarios always run to the end with a status and finite
//! numbers, never a panic; random edits of a scenario file are accepted or rejected with an
//! error, never a panic.
//!
//! The scenario cases are few (24) and short (3 to 12 steps) so that a debug build runs them
//! in seconds; `PROPTEST_CASES=500 cargo test --release --test proptest_scenarios` runs more.

use std::f64::consts::PI;

use proptest::prelude::*;
use proptest::test_runner::Config;
use recede::model::Integrator;
use recede::scenario::run;
use recede::scenario::{self, EstimatorKind, Scenario, Startup, Weighting};
use recede::sim::LoopSettings;

const STATUSES: [&str; 11] = [
    "converged",
    "acceptable",
    "filtered",
    "filter_non_finite",
    "filter_singular_innovation",
    "max_iterations",
    "time_limit",
    "infeasible",
    "stalled",
    "non_finite",
    "invalid_problem",
];

/// Everything random about a scenario, drawn independently.
#[derive(Debug, Clone)]
struct Draw {
    dt: f64,
    rk4: bool,
    steps: usize,
    mpc_horizon: usize,
    mhe_horizon: usize,
    state_weight: [f64; 3],
    control_weight: [f64; 2],
    terminal_weight: [f64; 3],
    half_width: [f64; 2],
    start: [f64; 3],
    goal: [f64; 3],
    tolerance: f64,
    actuator_std: [f64; 2],
    sensor_std: [f64; 2],
    prior_std: [f64; 3],
    ekf: bool,
    growing: bool,
    inverse_covariance: bool,
    seed: u64,
}

fn draw() -> impl Strategy<Value = Draw> {
    let unit3 = || [0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64];
    (
        (
            0.02..0.3f64,
            any::<bool>(),
            3usize..=12,
            1usize..=40,
            1usize..=40,
        ),
        (
            [0.0..10.0f64, 0.0..10.0f64, 0.0..10.0f64],
            [0.01..5.0f64, 0.01..5.0f64],
            [0.0..5.0f64, 0.0..5.0f64, 0.0..5.0f64],
        ),
        ([0.5..6.0f64, 0.5..6.0f64], unit3(), unit3(), 0.001..0.2f64),
        (
            [1e-4..0.05f64, 1e-3..0.1f64],
            [1e-4..0.2f64, 1e-3..0.1f64],
            [0.01..1.0f64, 0.01..1.0f64, 0.01..1.0f64],
        ),
        (any::<bool>(), any::<bool>(), any::<bool>(), any::<u64>()),
    )
        .prop_map(|(a, b, c, d, e)| {
            let (dt, rk4, steps, mpc_horizon, mhe_horizon) = a;
            let (state_weight, control_weight, terminal_weight) = b;
            let (half_width, start, goal, tolerance) = c;
            let (actuator_std, sensor_std, prior_std) = d;
            let (ekf, growing, inverse_covariance, seed) = e;
            Draw {
                dt,
                rk4,
                steps,
                mpc_horizon,
                mhe_horizon,
                state_weight,
                control_weight,
                terminal_weight,
                half_width,
                start,
                goal,
                tolerance,
                actuator_std,
                sensor_std,
                prior_std,
                ekf,
                growing,
                inverse_covariance,
                seed,
            }
        })
}

/// A point of the box `[-w, w]^2` and a heading in `[-pi/2, pi/2]` (the estimator's), from
/// unit coordinates.
fn place(unit: [f64; 3], w: [f64; 2]) -> [f64; 3] {
    [
        (2.0 * unit[0] - 1.0) * w[0],
        (2.0 * unit[1] - 1.0) * w[1],
        (2.0 * unit[2] - 1.0) * (PI / 2.0),
    ]
}

fn build(d: &Draw) -> Scenario {
    let mut s = Scenario::builtin("seed").unwrap();
    s.dt = d.dt;
    s.integrator = if d.rk4 {
        Integrator::Rk4
    } else {
        Integrator::Euler
    };
    s.duration = d.steps as f64 * d.dt;
    s.mpc.horizon = d.mpc_horizon;
    s.estimator.horizon = d.mhe_horizon;
    // Some state weight must be positive.
    s.mpc.state_weight = vec![
        d.state_weight[0] + 1e-3,
        d.state_weight[1],
        d.state_weight[2],
    ];
    s.mpc.control_weight = d.control_weight.to_vec();
    s.mpc.terminal_weight = d.terminal_weight.to_vec();
    for (i, &w) in d.half_width.iter().enumerate() {
        s.mpc.state_lower[i] = -w;
        s.mpc.state_upper[i] = w;
        s.estimator.state_lower[i] = -w;
        s.estimator.state_upper[i] = w;
    }
    s.start = place(d.start, d.half_width).to_vec();
    s.goal = place(d.goal, d.half_width).to_vec();
    s.goal_tolerance = d.tolerance;
    s.noise.actuator_std = d.actuator_std.to_vec();
    s.noise.sensor_std = Some(d.sensor_std.to_vec());
    s.estimator.prior_std = d.prior_std.to_vec();
    s.estimator.kind = if d.ekf {
        EstimatorKind::Ekf
    } else {
        EstimatorKind::Mhe
    };
    s.estimator.startup = if d.growing {
        Startup::Growing
    } else {
        Startup::Seed
    };
    s.estimator.weighting = if d.inverse_covariance {
        Weighting::InverseCovariance
    } else {
        Weighting::InverseStd
    };
    s
}

/// `PROPTEST_CASES` when set, else `default`.
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn all_finite<'a>(values: impl IntoIterator<Item = &'a f64>) -> bool {
    values.into_iter().all(|v| v.is_finite())
}

proptest! {
    #![proptest_config(Config {
        cases: cases(24),
        failure_persistence: None,
        ..Config::default()
    })]

    #[test]
    fn random_valid_scenarios_finish_with_finite_numbers(d in draw()) {
        let s = build(&d);
        prop_assert!(s.validate().is_ok(), "{:?}: {:?}", s.validate(), d);
        let mut noise = s.noise_source(d.seed).unwrap();
        let out = run(&s, &mut noise, &LoopSettings::default());
        let out = match out {
            Ok(out) => out,
            Err(e) => return Err(TestCaseError::fail(format!("{e} for {d:?}"))),
        };
        prop_assert!(!out.steps.is_empty() && out.steps.len() <= d.steps);
        for st in &out.steps {
            prop_assert!(STATUSES.contains(&st.mpc.status.as_str()), "{}", st.mpc.status);
            if let Some(e) = &st.estimator {
                prop_assert!(STATUSES.contains(&e.status.as_str()), "{}", e.status);
            }
            let numbers = st.truth.iter()
                .chain(&st.estimate)
                .chain(&st.measurement)
                .chain(&st.measurement_clean)
                .chain(&st.control_commanded)
                .chain(&st.control_applied)
                .chain(st.predicted.iter().flatten());
            prop_assert!(all_finite(numbers), "step {}: {:?} for {:?}", st.step, st, d);
            // The controller keeps its commands within the control bounds.
            for i in 0..2 {
                let c = st.control_commanded[i];
                prop_assert!(c >= s.mpc.control_lower[i] - 1e-9 && c <= s.mpc.control_upper[i] + 1e-9);
            }
        }
        let sum = &out.summary;
        prop_assert!(all_finite(&sum.rmse));
        prop_assert!(all_finite(&[sum.final_estimate_distance, sum.final_truth_distance, sum.final_time]));
        prop_assert!(all_finite(out.final_truth.iter().chain(&out.final_estimate)));
        prop_assert_eq!(sum.steps, out.steps.len());
    }
}

proptest! {
    #![proptest_config(Config {
        cases: cases(256),
        failure_persistence: None,
        ..Config::default()
    })]

    /// Random byte edits of every preset: parsed and validated, or rejected, never a panic.
    #[test]
    fn edited_scenario_files_never_panic(
        preset in 0usize..4,
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..6),
    ) {
        let name = scenario::builtin_names()[preset];
        let mut bytes = scenario::builtin_toml(name).unwrap().as_bytes().to_vec();
        for (at, byte, op) in edits {
            let len = bytes.len();
            match op {
                0 if len > 0 => bytes[at.index(len)] = byte,
                1 => bytes.insert(at.index(len + 1), byte),
                _ if len > 0 => {
                    bytes.remove(at.index(len));
                }
                _ => {}
            }
        }
        let text = String::from_utf8_lossy(&bytes);
        match Scenario::from_toml_str(&text) {
            Ok(s) => prop_assert!(s.validate().is_ok()),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}
