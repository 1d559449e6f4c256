//! The estimation limit in the Monte Carlo ([`montecarlo::cramer_rao_bound`]): on a
//! linear-Gaussian scenario (a double integrator written as equations, a linear position
//! sensor) the bound along a run is the Kalman filter's covariance, computed here by hand,
//! at every time, for both start-ups; with the start drawn from the filter's own prior (and
//! every measurement noisy, `y_0` included) the Kalman filter attains the bound, at every
//! time and in RMSE, within the Monte Carlo error derived here from the filter's own error
//! covariances; and no estimator's RMSE is below the bound by more than a few standard
//! errors, on the linear case and on the seed task.

use nalgebra::{Matrix2, RowVector2, Vector2};
use recede::montecarlo::{self, bound_trace, Options};
use recede::noise::NoiseSource;
use recede::scenario::{ArrivalKind, EstimatorKind, Scenario, Startup, Weighting};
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
fn kalman(p: Matrix2<f64>, first: usize, last: usize) -> Vec<Matrix2<f64>> {
    kalman_with_transitions(p, first, last).0
}

/// [`kalman`], and the error transitions `F_k = (I - G_k H) A` (`F_first` = identity): the
/// filter's error is `e_k = F_k e_(k-1) + (noise of time k)`, so that
/// `Cov(e_k, e_j) = F_k ... F_(j+1) P_j` for `j <= k`.
fn kalman_with_transitions(
    mut p: Matrix2<f64>,
    first: usize,
    last: usize,
) -> (Vec<Matrix2<f64>>, Vec<Matrix2<f64>>) {
    let a = Matrix2::new(1.0, DT, 0.0, 1.0);
    let b = Vector2::new(0.0, DT);
    let h = RowVector2::new(1.0, 0.0);
    let r = SENSOR_STD * SENSOR_STD;
    let mut out = Vec::new();
    let mut transitions = Vec::new();
    for k in first..=last {
        let mut transition = Matrix2::identity();
        if k > first {
            p = a * p * a.transpose() + b * b.transpose() * (ACTUATOR_STD * ACTUATOR_STD);
            transition = a;
        }
        let s = (h * p * h.transpose())[(0, 0)] + r;
        let gain = p * h.transpose() / s;
        let update = Matrix2::identity() - gain * h;
        p = update * p;
        out.push(p);
        transitions.push(update * transition);
    }
    (out, transitions)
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
        assert!(
            stats.mean < upper,
            "{name}: mean RMSE / bound {}",
            stats.mean
        );
    }
    squared_ratio_not_below_one(&r, "ekf");
    for run in &r.runs {
        let b = run
            .outcome
            .bound_rmse
            .as_ref()
            .expect("every run has a bound");
        assert!(b.iter().all(|v| v.is_finite() && *v > 0.0), "{b:?}");
    }
}

/// The linear scenario with the start drawn from the estimator's own prior
/// (`start_std = prior_std`), growing start-up, the given estimator; the MHE's the
/// propagated (`kalman`) arrival cost, inverse-covariance weights and no bounds, so that
/// on this linear-Gaussian problem it is a Kalman filter too.
fn linear_drawn(kind: EstimatorKind) -> Scenario {
    let noise = format!("start_std = [{}, {}]", PRIOR_STD[0], PRIOR_STD[1]);
    let mut s = linear_with("growing", &noise);
    s.estimator.kind = kind;
    s.estimator.arrival = Some(ArrivalKind::Kalman);
    s.estimator.weighting = Weighting::InverseCovariance;
    s.estimator.control_lower = vec![f64::NEG_INFINITY];
    s.estimator.control_upper = vec![f64::INFINITY];
    s.validate().expect("valid");
    s
}

/// Runs of the linear scenario: per seed, the squared error `e_k[i]^2` of every time the
/// estimator produced (times `1..=K`), the run's RMSE and its bound.
struct LinearRuns {
    errors: Vec<Vec<[f64; 2]>>,
    rmse: Vec<[f64; 2]>,
    bound: Vec<[f64; 2]>,
}

impl LinearRuns {
    /// Each run's `(RMSE / bound)^2` of state `i`.
    fn squared_ratios(&self, i: usize) -> impl Iterator<Item = f64> + Clone + '_ {
        self.rmse
            .iter()
            .zip(&self.bound)
            .map(move |(r, b)| (r[i] / b[i]).powi(2))
    }
}

fn linear_runs(s: &Scenario, seeds: std::ops::Range<u64>) -> LinearRuns {
    linear_runs_with(s, seeds, false)
}

/// [`linear_runs`]; with `clean_y0`, each seed's noise without the first measurement's
/// (the experiment as the loop ran it before `y_0` was noisy).
fn linear_runs_with(s: &Scenario, seeds: std::ops::Range<u64>, clean_y0: bool) -> LinearRuns {
    let mut out = LinearRuns {
        errors: Vec::new(),
        rmse: Vec::new(),
        bound: Vec::new(),
    };
    for seed in seeds {
        let mut noise = s.noise_source(seed).unwrap();
        if clean_y0 {
            let mut rows: Vec<_> = (0..=STEPS).map(|k| noise.sample(k).unwrap()).collect();
            rows[0].start_sensor.clear();
            noise = NoiseSource::Replay(rows);
        }
        let r = recede::scenario::run(s, &mut noise, &LoopSettings::default()).unwrap();
        assert_eq!(
            r.steps.len(),
            STEPS,
            "seed {seed}: the run lasts the duration"
        );
        assert!(r.steps[1..].iter().all(|st| st.estimator.is_some()));
        let sq = |est: &[f64], truth: &[f64]| [0, 1].map(|i| (est[i] - truth[i]).powi(2));
        let mut e: Vec<[f64; 2]> = r.steps[1..]
            .iter()
            .map(|st| sq(&st.estimate, &st.truth))
            .collect();
        e.push(sq(&r.final_estimate, &r.final_truth));
        out.errors.push(e);
        out.rmse.push([r.summary.rmse[0], r.summary.rmse[1]]);
        let b = montecarlo::cramer_rao_bound(s, &r).expect("a bound");
        out.bound.push([b[0], b[1]]);
    }
    out
}

/// The linear scenario's runs last `duration / dt` steps: the goal tolerance is never met.
const STEPS: usize = 30;

/// The seeds of the linear Monte Carlo: each run is 30 steps of a 2-state problem, so a
/// thousand take about a second, and resolve a 20 % shortfall in one time's error.
const LINEAR_SEEDS: u64 = 1000;

/// The bound's variance at times `1..=K` of the linear scenario with the drawn start, the
/// filter's error covariances between those times for state `i` (`C[k][j] =
/// Cov(e_k[i], e_j[i])`).
fn linear_error_covariance(i: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let p0 = Matrix2::from_diagonal(&Vector2::new(
        PRIOR_STD[0] * PRIOR_STD[0],
        PRIOR_STD[1] * PRIOR_STD[1],
    ));
    let (p, f) = kalman_with_transitions(p0, 0, STEPS);
    let n = STEPS + 1;
    let mut c = vec![vec![0.0; n]; n];
    for j in 0..n {
        let mut m = p[j];
        c[j][j] = m[(i, i)];
        for k in j + 1..n {
            m = f[k] * m;
            c[k][j] = m[(i, i)];
            c[j][k] = m[(i, i)];
        }
    }
    let variance = p.iter().map(|p| p[(i, i)]).collect::<Vec<_>>();
    // Time 0's estimate is the prior mean, not the filter's: it does not count.
    let c = c[1..].iter().map(|row| row[1..].to_vec()).collect();
    (variance[1..].to_vec(), c)
}

fn mean_and_se(v: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = v.clone().count() as f64;
    let mean = v.clone().sum::<f64>() / n;
    let var = v.map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// The Kalman filter with its prior the truth's start distribution is the minimum mean
/// squared error estimator, and on a linear-Gaussian problem the bound is its covariance:
/// at every time `E[e_k^2] = P_k`. A Gaussian `e` has `Var(e^2 / P) = 2`, so over `n`
/// seeds the mean of `e_k^2 / P_k` is 1 within `z sqrt(2 / n)`; `z = 4.5` over the 60
/// (time, state) pairs leaves a false alarm of about `60 * 7e-6`. The experiment the loop
/// ran before, with a noise-free `y_0`, fails it: the filter, weighting `y_0` as noisy, is
/// then better than its covariance says, 0.66 of it in p at time 1 (by the same recursion
/// with `y_0`'s noise left out), 11 standard errors below 1.
#[test]
fn on_a_linear_gaussian_scenario_the_kalman_filter_attains_the_bound_at_every_time() {
    let s = linear_drawn(EstimatorKind::Ekf);
    let tolerance = 4.5 * (2.0 / LINEAR_SEEDS as f64).sqrt();
    let ratio = |runs: &LinearRuns, i: usize, k: usize, p: f64| {
        runs.errors.iter().map(|e| e[k][i]).sum::<f64>() / LINEAR_SEEDS as f64 / p
    };
    let runs = linear_runs(&s, 0..LINEAR_SEEDS);
    for i in 0..2 {
        let (variance, _) = linear_error_covariance(i);
        for (k, &p) in variance.iter().enumerate() {
            let r = ratio(&runs, i, k, p);
            assert!(
                (r - 1.0).abs() <= tolerance,
                "state {i}, time {}: mean e^2 / P = {r} (tolerance {tolerance})",
                k + 1
            );
        }
    }
    let clean = linear_runs_with(&s, 0..LINEAR_SEEDS, true);
    let (variance, _) = linear_error_covariance(0);
    let r = ratio(&clean, 0, 0, variance[0]);
    assert!(
        r < 1.0 - tolerance,
        "with a noise-free y_0 the filter's error at time 1 is {r} of P"
    );
}

/// The same in the Monte Carlo's terms: per run `(RMSE / bound)^2 = mean_k e_k^2 /
/// mean_k P_k` has expectation exactly 1 for the Kalman filter, and variance
/// `2 sum_(k,j) Cov(e_k, e_j)^2 / (K mean_k P_k)^2` (Gaussian errors), computed from the
/// filter's error transitions; the mean over the seeds is 1 within 4 of its standard errors.
/// The MHE with the propagated arrival cost is a Kalman filter here too, and is held to
/// the same. (The mean of RMSE / bound itself is a little below 1 for the optimal
/// estimator, by Jensen's inequality: about `Var / 8`.)
#[test]
fn on_a_linear_gaussian_scenario_the_kalman_filter_and_the_mhe_have_rmse_at_the_bound() {
    for kind in [EstimatorKind::Ekf, EstimatorKind::Mhe] {
        let s = linear_drawn(kind);
        let runs = linear_runs(&s, 0..LINEAR_SEEDS);
        for i in 0..2 {
            let (variance, c) = linear_error_covariance(i);
            let k = variance.len() as f64;
            let b2 = variance.iter().sum::<f64>() / k;
            for b in &runs.bound {
                assert!((b[i] * b[i] - b2).abs() <= 1e-12 * b2, "{kind:?}: {b:?}");
            }
            let sum_sq: f64 = c.iter().flatten().map(|v| v * v).sum();
            let sd = (2.0 * sum_sq).sqrt() / (k * b2);
            let se = sd / (LINEAR_SEEDS as f64).sqrt();
            let (mean, sample_se) = mean_and_se(runs.squared_ratios(i));
            assert!(
                (mean - 1.0).abs() <= 4.0 * se,
                "{kind:?}, state {i}: mean (RMSE / bound)^2 = {mean}, SE {se}"
            );
            // The derived spread is the one the runs show (its own SE is about 1/sqrt(2n)
            // relative for Gaussian, more with the heavier tail of a sum of squares).
            assert!(
                (sample_se / se - 1.0).abs() < 0.25,
                "{kind:?}, state {i}: sample SE {sample_se} vs derived {se}"
            );
        }
    }
}

/// No estimator beats the bound by more than the Monte Carlo error: a mismatched prior
/// (the EKF told a prior 3x wider or narrower than the start's spread) and the MHE with
/// the fixed arrival weight are suboptimal, so their mean `(RMSE / bound)^2` is at least
/// `1 - 3 SE` (the sample standard error over the seeds). Not the mean of RMSE / bound: for
/// the Kalman filter itself that is about `1 - Var((RMSE / bound)^2) / 8`: 0.97 in p, 0.93 in v.
#[test]
fn on_a_linear_gaussian_scenario_no_estimator_is_below_the_bound() {
    let mut cases = Vec::new();
    for factor in [3.0, 1.0 / 3.0] {
        let mut s = linear_drawn(EstimatorKind::Ekf);
        s.estimator.prior_std = PRIOR_STD.iter().map(|v| v * factor).collect();
        cases.push((format!("ekf, prior x {factor}"), s));
    }
    let mut fixed = linear_drawn(EstimatorKind::Mhe);
    fixed.estimator.arrival = Some(ArrivalKind::Fixed);
    cases.push(("mhe, fixed arrival".into(), fixed));
    for (name, s) in cases {
        let runs = linear_runs(&s, 0..LINEAR_SEEDS / 2);
        for i in 0..2 {
            let (mean, se) = mean_and_se(runs.squared_ratios(i));
            assert!(
                mean >= 1.0 - 3.0 * se,
                "{name}, state {i}: mean (RMSE / bound)^2 {mean}, SE {se}"
            );
        }
    }
}

/// The bound is on the expected squared error, so per run `E[(RMSE / bound)^2] >= 1` (the
/// mean of `RMSE / bound` itself is lower by Jensen's inequality, the more so the fewer
/// independent errors a run holds: on the seed task an estimator at the bound has a mean
/// ratio of about 0.9). Over the runs the mean squared ratio is at least `1 - 3 SE` (the
/// sample standard error).
fn squared_ratio_not_below_one(r: &montecarlo::MonteCarloResult, name: &str) {
    let states = r.summary.states.len();
    for i in 0..states {
        let squared = r.runs.iter().map(|run| {
            let b = run.outcome.bound_rmse.as_ref().expect("a bound")[i];
            (run.outcome.summary.rmse[i] / b).powi(2)
        });
        let (mean, se) = mean_and_se(squared);
        assert!(
            mean >= 1.0 - 3.0 * se,
            "{name}, {}: mean (RMSE / bound)^2 {mean}, SE {se}",
            r.summary.states[i]
        );
    }
}

fn variant(file: &str) -> Scenario {
    let path = format!("{}/../../docs/scenarios/{file}", env!("CARGO_MANIFEST_DIR"));
    let s = Scenario::from_file(&path).expect("the docs' scenario");
    assert!(!s.noise.start_std.is_empty(), "{file} draws its start");
    s
}

/// The nonlinear tasks of the README's "MHE or EKF?": the MHE with the propagated arrival
/// cost is close to the bound there (mean squared ratio 0.92-1.07 over 200 seeds), so these
/// check that it is not below it, on 40 seeds each.
#[test]
fn the_mhe_on_the_nonlinear_variants_is_not_below_the_bound() {
    let bound: &montecarlo::BoundFn = &montecarlo::cramer_rao_bound;
    let options = Options {
        jobs: 1,
        bound: Some(bound),
    };
    for file in [
        "landmarks-kalman.toml",
        "seed-kalman.toml",
        "workshop-kalman.toml",
    ] {
        let s = variant(file);
        assert_eq!(s.estimator.kind, EstimatorKind::Mhe);
        let r = montecarlo::run_with(&s, 0..40, &options, |_| {}).unwrap();
        assert_eq!(r.summary.finished, 40, "{file}");
        squared_ratio_not_below_one(&r, file);
    }
}
