//! The step-by-step MPC and estimator of a scenario (`build_planner`, `build_estimator`)
//! against the closed loop they are built like: fed a run's own inputs, they reproduce
//! that run's commands and estimates exactly.

use recede::model::{Discretized, Integrator, Unicycle};
use recede::ocp::{CircleObstacle, ProblemDataError, TrackingOcp};
use recede::scenario::{build_estimator, build_planner, run, Scenario};
use recede::sim::{LoopSettings, RunRecord};
use recede::solver::SolverSettings;

fn scenario(name: &str) -> Scenario {
    Scenario::builtin(name).unwrap()
}

fn run_of(s: &Scenario, seed: u64) -> RunRecord {
    let mut noise = s.noise_source(seed).unwrap();
    run(s, &mut noise, &LoopSettings::default()).unwrap()
}

/// Feeds the estimator the run's commanded controls and measurements (the ground truth
/// during a seeded start-up) and checks every estimate, status and iteration count.
fn estimator_reproduces(s: &Scenario, expected_name: &str) {
    let record = run_of(s, 3);
    assert!(record.steps.len() > 10, "{}: a run of some length", s.name);
    let mut est = build_estimator(s, SolverSettings::default()).unwrap();
    assert_eq!(est.name(), expected_name);
    assert_eq!(est.num_states(), record.names.states.len());
    assert_eq!(est.num_outputs(), record.names.outputs.len());
    assert_eq!(est.estimate(), s.start);
    let mut updates = 0;
    for k in 1..record.steps.len() {
        let (prev, now) = (&record.steps[k - 1], &record.steps[k]);
        if k <= est.known_updates() {
            est.observe_known(&prev.control_commanded, &now.measurement, &now.truth)
                .unwrap();
            assert!(now.estimator.is_none());
        } else {
            let step = est
                .update(&prev.control_commanded, &now.measurement)
                .unwrap();
            let solve = now.estimator.as_ref().expect("an estimator record");
            assert_eq!(step.outcome, solve.status, "{} step {k}", s.name);
            assert_eq!(step.iterations, solve.iterations, "{} step {k}", s.name);
            assert_eq!(step.fallback, solve.fallback, "{} step {k}", s.name);
            assert_eq!(step.estimate, now.estimate, "{} step {k}", s.name);
            updates += 1;
        }
        assert_eq!(est.estimate(), now.estimate, "{} step {k}", s.name);
    }
    assert!(updates > 5, "{}: the estimator itself ran", s.name);
}

#[test]
fn the_seeds_mhe_reproduces_the_runs_estimates() {
    let s = scenario("seed");
    estimator_reproduces(&s, "mhe");
    assert_eq!(
        build_estimator(&s, SolverSettings::default())
            .unwrap()
            .known_updates(),
        s.estimator.horizon - 1
    );
}

#[test]
fn the_cars_mhe_with_a_growing_window_reproduces_the_runs_estimates() {
    let s = scenario("car");
    estimator_reproduces(&s, "mhe");
    let est = build_estimator(&s, SolverSettings::default()).unwrap();
    assert_eq!(est.known_updates(), 0);
}

#[test]
fn an_ekf_scenario_gives_its_ekf_and_reproduces_the_runs_estimates() {
    let text = recede::scenario::builtin_toml("seed")
        .unwrap()
        .replace("kind = \"mhe\"", "kind = \"ekf\"");
    let s = Scenario::from_toml_str(&text).unwrap();
    estimator_reproduces(&s, "ekf");
}

#[test]
fn the_planner_stepped_along_a_runs_estimates_and_times_gives_its_commands() {
    for name in ["tracking", "seed"] {
        let s = scenario(name);
        let record = run_of(&s, 1);
        let mut mpc = build_planner(&s, SolverSettings::default()).unwrap();
        for step in &record.steps {
            let plan = mpc.plan_at(&step.estimate, step.t);
            assert_eq!(
                plan.control, step.control_commanded,
                "{name} t = {}",
                step.t
            );
            assert_eq!(plan.fallback, step.mpc.fallback);
            assert_eq!(plan.states, step.predicted, "{name} t = {}", step.t);
        }
    }
}

#[test]
fn a_moving_reference_changes_the_plan_with_time() {
    let s = scenario("tracking");
    let x = s.start.clone();
    let mut at_zero = build_planner(&s, SolverSettings::default()).unwrap();
    let mut later = build_planner(&s, SolverSettings::default()).unwrap();
    let (a, b) = (at_zero.plan(&x), later.plan_at(&x, 5.0));
    assert_eq!(at_zero.plan_at(&x, 0.0).control.len(), 2);
    assert!(
        a.control
            .iter()
            .zip(&b.control)
            .any(|(p, q)| (p - q).abs() > 1e-3),
        "{:?} vs {:?}",
        a.control,
        b.control
    );
}

#[test]
fn bad_vectors_are_refused_with_their_name() {
    let mut est = build_estimator(&scenario("seed"), SolverSettings::default()).unwrap();
    let ny = est.num_outputs();
    let err = est.update(&[0.0], &vec![0.0; ny]).unwrap_err();
    assert_eq!(err.to_string(), "u: expected 2 controls, got 1");
    let mut y = vec![0.0; ny];
    y[1] = f64::NAN;
    let err = est.update(&[0.0, 0.0], &y).unwrap_err();
    assert_eq!(err.to_string(), "y[1]: must be finite, got NaN");
    assert!(est.measure(&[0.0; 2]).is_err());
    // A refused update leaves the estimator as it was.
    assert_eq!(est.estimate(), vec![0.0, 0.0, 0.0]);
}

#[test]
fn obstacles_are_checked_by_their_setter() {
    let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let mut ocp = TrackingOcp::new(model, 5, [1.0; 3], [0.0; 2], [1.0; 3], [0.1; 2]);
    let good = CircleObstacle {
        x: 0.5,
        y: 0.5,
        clearance: 0.3,
    };
    ocp.set_obstacles(&[good]).unwrap();
    let bad = CircleObstacle {
        clearance: 0.0,
        ..good
    };
    let err = ocp.set_obstacles(&[good, bad]).unwrap_err();
    assert!(matches!(
        err,
        ProblemDataError::Invalid {
            name: "obstacles",
            index: 1,
            ..
        }
    ));
    assert_eq!(
        err.to_string(),
        "obstacles[1]: clearance must be finite and positive, got 0"
    );
    let far = CircleObstacle {
        x: f64::INFINITY,
        ..good
    };
    assert!(ocp.set_obstacles(&[far]).is_err());
    // A refused list leaves the problem as it was.
    assert_eq!(ocp.obstacles(), &[good]);
}
