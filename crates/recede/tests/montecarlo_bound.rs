//! The estimation limit in the Monte Carlo ([`montecarlo::cramer_rao_bound`]): on a
//! linear-Gaussian scenario (a double integrator written as equations, a linear position
//! sensor) the bound along a run is the Kalman filter's covariance, computed here by hand,
//! at every time, for both start-ups; and on the seed scenario the EKF's RMSE is not below
//! the bound (on average over seeds, with a tolerance for the finite sample).

use nalgebra::{Matrix2, RowVector2, Vector2};
use recede::montecarlo::{self, bound_trace, Options};
use recede::scenario::{EstimatorKind, Scenario, Startup};
use recede::sim::LoopSettings;

const DT: f64 = 0.1;
const ACTUATOR_STD: f64 = 0.2;
const SENSOR_STD: f64 = 0.05;
const PRIOR_STD: [f64; 2] = [0.1, 0.2];
const HORIZON: usize = 5;

fn linear(startup: &str) -> Scenario {
    linear_with(startup, "")
}

/// The linear scenario with `noise` appended to its `[noise]` table.
fn linear_with(startup: &str, noise: &str) -> Scenario {
    let text = format!(
        r#"
name = "linear"
description = "double integrator, linear sensor"
dt = {DT}
integrator = "euler"
duration = 3.0
start = [0.0, 0.0]
goal = [1.0, 0.0]
goal_control = [0.0]
goal_tolerance = 1e-9
robot_diameter = 0.3

[model]
kind = "equations"
states = ["p", "v"]
controls = ["a"]
rhs = ["v", "a"]

[reference]
kind = "goal"

[mpc]
horizon = 10
state_weight = [10.0, 1.0]
control_weight = [0.1]
terminal_weight = [10.0, 1.0]
state_lower = [-inf, -inf]
state_upper = [inf, inf]
control_lower = [-5.0]
control_upper = [5.0]

[estimator]
kind = "ekf"
horizon = {HORIZON}
weighting = "inverse_covariance"
startup = "{startup}"
prior_std = [{}, {}]
state_lower = [-inf, -inf]
state_upper = [inf, inf]
control_lower = [-10.0]
control_upper = [10.0]

[noise]
actuator_std = [{ACTUATOR_STD}]
{noise}

[[sensors]]
kind = "equations"
outputs = ["p"]
names = ["pos"]
std = [{SENSOR_STD}]
"#,
        PRIOR_STD[0], PRIOR_STD[1]
    );
    let s = Scenario::from_toml_str(&text).expect("a valid scenario");
    s.validate().expect("valid");
    s
}

/// The Kalman filter's covariance recursion, by hand: `P_k` after the measurement of time
/// `k`, for `k = first ..= last`, from `p` before the measurement of time `first`.
fn kalman(mut p: Matrix2<f64>, first: usize, last: usize) -> Vec<Matrix2<f64>> {
    let a = Matrix2::new(1.0, DT, 0.0, 1.0);
    let b = Vector2::new(0.0, DT);
    let h = RowVector2::new(1.0, 0.0);
    let r = SENSOR_STD * SENSOR_STD;
    let mut out = Vec::new();
    for k in first..=last {
        if k > first {
            p = a * p * a.transpose() + b * b.transpose() * (ACTUATOR_STD * ACTUATOR_STD);
        }
        let s = (h * p * h.transpose())[(0, 0)] + r;
        let gain = p * h.transpose() / s;
        p = (Matrix2::identity() - gain * h) * p;
        out.push(p);
    }
    out
}

fn check_against_kalman(startup: &str, first: usize, p_first: Matrix2<f64>) {
    check_scenario_against_kalman(linear(startup), startup, first, p_first);
}

fn check_scenario_against_kalman(s: Scenario, startup: &str, first: usize, p_first: Matrix2<f64>) {
    let mut noise = s.noise_source(7).unwrap();
    let record = recede::scenario::run(&s, &mut noise, &LoopSettings::default()).unwrap();
    let last = record.steps.len();
    assert!(last > 20, "the run is long enough: {last} steps");
    let trace = bound_trace(&s, &record).unwrap().expect("a bound");
    assert_eq!(trace.first, first);
    let expected = kalman(p_first, first, last);
    assert_eq!(trace.variance.len(), expected.len());
    for (k, (got, want)) in trace.variance.iter().zip(&expected).enumerate() {
        for i in 0..2 {
            let (g, w) = (got[i], want[(i, i)]);
            assert!(
                (g - w).abs() <= 1e-12 + 1e-9 * w,
                "time {}: state {i}: bound {g} vs Kalman {w}",
                first + k
            );
        }
    }
    // The RMS covers the times the RMSE covers: the estimator's (from the first noisy
    // measurement on) and the final one.
    let from = first
        .max(1)
        .max(if startup == "seed" { HORIZON } else { 0 });
    let counted = &expected[from - first..];
    let rms = montecarlo::cramer_rao_bound(&s, &record).unwrap();
    for (i, got) in rms.iter().enumerate() {
        let want = (counted.iter().map(|p| p[(i, i)]).sum::<f64>() / counted.len() as f64).sqrt();
        assert!(
            (got - want).abs() <= 1e-12 * want,
            "state {i}: {got} vs {want}"
        );
    }
}

#[test]
fn on_a_linear_scenario_with_the_growing_start_up_the_bound_is_the_kalman_covariance() {
    // The truth starts at the prior mean, so the bound starts from the known start.
    check_against_kalman("growing", 0, Matrix2::zeros());
}

/// The start drawn with a std other than the estimator's prior (0.3 vs 0.1 on p, 0.05 vs
/// 0.2 on v): the bound is for the true distribution of the start, so it starts from
/// `diag(start_std^2)`, not from the prior.
const START_STD: [f64; 2] = [0.3, 0.05];

#[test]
fn with_a_drawn_start_the_bound_starts_from_the_start_covariance_not_the_prior() {
    let noise = format!("start_std = [{}, {}]", START_STD[0], START_STD[1]);
    let s = linear_with("growing", &noise);
    let p0 = Matrix2::from_diagonal(&Vector2::new(
        START_STD[0] * START_STD[0],
        START_STD[1] * START_STD[1],
    ));
    check_scenario_against_kalman(s.clone(), "growing", 0, p0);
    // The seed start-up hands the truth over until `horizon - 1`: the draw changes nothing.
    let seed = linear_with("seed", &noise);
    check_scenario_against_kalman(seed, "seed", HORIZON - 1, Matrix2::zeros());
    // And the run did start off `start`: the truth's first state is the drawn one.
    let mut noise = s.noise_source(7).unwrap();
    let record = recede::scenario::run(&s, &mut noise, &LoopSettings::default()).unwrap();
    let x0 = &record.steps[0].truth;
    assert!(x0[0] != 0.0 && x0[1] != 0.0, "{x0:?}");
    assert_eq!(record.steps[0].estimate, [0.0, 0.0]);
}

#[test]
fn with_the_seed_start_up_the_bound_starts_from_the_truth_known_at_the_last_known_step() {
    check_against_kalman("seed", HORIZON - 1, Matrix2::zeros());
}

#[test]
fn the_ekf_on_the_seed_scenario_is_not_below_the_bound() {
    ekf_on_the_seed_is_not_below_the_bound(Startup::Seed);
}

/// With the growing start-up the estimators start at the truth: a bound from the prior's
/// covariance instead of the known start was beaten by 10-30 %, which this catches.
#[test]
fn the_ekf_on_the_seed_task_with_the_growing_start_up_is_not_below_the_bound() {
    ekf_on_the_seed_is_not_below_the_bound(Startup::Growing);
}

/// The standard experiment: the truth's start drawn from the EKF's own prior. The bound
/// then starts from that prior's covariance, and the EKF is not below it.
#[test]
fn the_ekf_with_a_start_drawn_from_its_prior_is_not_below_the_bound() {
    let mut s = Scenario::builtin("seed").unwrap();
    s.noise.start_std = s.estimator.prior_std.clone();
    ekf_is_not_below_the_bound(s, Startup::Growing);
}

/// A start drawn wider than the EKF's prior (twice its std): a mismatched prior, and still
/// a bound, since it is for the true distribution of the start.
#[test]
fn the_ekf_with_a_start_drawn_wider_than_its_prior_is_not_below_the_bound() {
    let mut s = Scenario::builtin("seed").unwrap();
    s.noise.start_std = s.estimator.prior_std.iter().map(|v| 2.0 * v).collect();
    ekf_is_not_below_the_bound(s, Startup::Growing);
}

fn ekf_on_the_seed_is_not_below_the_bound(startup: Startup) {
    ekf_is_not_below_the_bound(Scenario::builtin("seed").unwrap(), startup);
}

/// With the start drawn the EKF linearises at `start`, which on the seed is the beacon
/// itself, and diverges on most seeds (RMSE 100-200x the bound): the bound must still hold,
/// but there is no sensible upper limit on the ratio.
fn ekf_is_not_below_the_bound(s: Scenario, startup: Startup) {
    let drawn = !s.noise.start_std.is_empty();
    ekf_ratio_within(s, startup, if drawn { f64::INFINITY } else { 5.0 });
}

fn ekf_ratio_within(mut s: Scenario, startup: Startup, upper: f64) {
    s.estimator.kind = EstimatorKind::Ekf;
    s.estimator.startup = startup;
    let bound: &montecarlo::BoundFn = &montecarlo::cramer_rao_bound;
    let options = Options {
        jobs: 1,
        bound: Some(bound),
    };
    let r = montecarlo::run_with(&s, 1..9, &options, |_| {}).unwrap();
    assert_eq!(r.summary.finished, 8);
    let ratios = r.summary.rmse_over_bound.as_ref().expect("ratios");
    for (name, stats) in r.summary.states.iter().zip(ratios) {
        assert_eq!(stats.count, 8, "{name}");
        // The bound holds on the expected squared error: a finite sample's mean ratio may
        // fall a little below 1, not far.
        assert!(
            stats.mean >= 0.85,
            "{name}: mean RMSE / bound {}",
            stats.mean
        );
        assert!(
            stats.mean < upper,
            "{name}: mean RMSE / bound {}",
            stats.mean
        );
    }
    for run in &r.runs {
        let b = run
            .outcome
            .bound_rmse
            .as_ref()
            .expect("every run has a bound");
        assert!(b.iter().all(|v| v.is_finite() && *v > 0.0), "{b:?}");
    }
}
