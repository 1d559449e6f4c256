//! Hard cases: the solver fed NaN or infinite data, infeasible and ill-posed problems, a
//! goal outside the bounds, the robot starting exactly at the sensor, a goal heading of pi
//! reached from -pi, and a goal behind the sensor (where the seed's `atan(py / px)` is
//! wrong). Every one ends with a status or an error, never a panic or a hang.
//!
//! The closed-loop cases use the seed scenario with shorter horizons (MPC N = 15, MHE
//! window 10), so that a debug build runs each in a few seconds.

use std::f64::consts::PI;
use std::time::{Duration, Instant};

use recede::mhe::Mhe;
use recede::model::{measure, wrap_angle, Discretized, Integrator, RangeBearing, Unicycle};
use recede::mpc::Mpc;
use recede::ocp::{Bounds, EstimationOcp, TrackingOcp};
use recede::scenario::run;
use recede::scenario::{EstimatorKind, Scenario, Startup};
use recede::sim::{LoopSettings, RunOutput};
use recede::solver::{SolveStatus, Solver, SolverSettings};

const MODEL: Discretized<Unicycle> = Discretized {
    model: Unicycle,
    dt: 0.1,
    integrator: Integrator::Euler,
};

/// The seed's MPC problem over `horizon` steps from `x0`.
fn seed_mpc(horizon: usize, x0: [f64; 3]) -> TrackingOcp<Discretized<Unicycle>, 3, 2> {
    let mut ocp = TrackingOcp::new(
        MODEL,
        horizon,
        [3.5, 3.5, 0.0],
        [0.0, 0.0],
        [1.0, 5.0, 0.5],
        [0.05, 0.05],
    );
    ocp.initial_state = x0;
    ocp.state_bounds = Bounds::new([-4.0, -4.0, f64::NEG_INFINITY], [4.0, 4.0, f64::INFINITY]);
    ocp.control_bounds = Bounds::new([-0.6, -PI / 4.0], [0.6, PI / 4.0]);
    ocp
}

fn solve_mpc(ocp: &TrackingOcp<Discretized<Unicycle>, 3, 2>) -> (SolveStatus, Duration) {
    let mut solver = Solver::<3, 2>::new(
        ocp.initial_state.len().max(20),
        0,
        SolverSettings::default(),
    )
    .unwrap();
    solver.initialize_constant(ocp, [0.0, 0.0, 0.0], [0.0, 0.0]);
    let started = Instant::now();
    let info = solver.solve(ocp);
    (info.status, started.elapsed())
}

#[test]
fn the_solver_reports_non_finite_data_as_a_status() {
    let finite = seed_mpc(10, [0.0, 0.0, 0.0]);
    assert_eq!(solve_mpc(&finite).0, SolveStatus::Converged);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut ocp = seed_mpc(10, [0.0, 0.0, 0.0]);
        ocp.initial_state = [0.0, bad, 0.0];
        assert_eq!(
            solve_mpc(&ocp).0,
            SolveStatus::NonFinite,
            "initial state {bad}"
        );

        let mut ocp = seed_mpc(10, [0.0, 0.0, 0.0]);
        ocp.set_reference_at(4, [bad, 3.5, 0.0], [0.0, 0.0])
            .unwrap();
        assert_eq!(solve_mpc(&ocp).0, SolveStatus::NonFinite, "reference {bad}");

        let mut ocp = seed_mpc(10, [0.0, 0.0, 0.0]);
        let x2 = ocp.state_ref()[2];
        ocp.set_reference_at(2, x2, [0.0, bad]).unwrap();
        assert_eq!(
            solve_mpc(&ocp).0,
            SolveStatus::NonFinite,
            "control reference {bad}"
        );

        let mut ocp = seed_mpc(10, [0.0, 0.0, 0.0]);
        ocp.state_weight = [1.0, bad, 0.5];
        assert_eq!(solve_mpc(&ocp).0, SolveStatus::NonFinite, "weight {bad}");
    }
    // A NaN bound is non-finite data; a NaN model time step too.
    let mut ocp = seed_mpc(10, [0.0, 0.0, 0.0]);
    ocp.control_bounds.upper[0] = f64::NAN;
    assert_eq!(solve_mpc(&ocp).0, SolveStatus::NonFinite);
    let mut ocp = seed_mpc(10, [0.0, 0.0, 0.0]);
    ocp.model.dt = f64::NAN;
    assert_eq!(solve_mpc(&ocp).0, SolveStatus::NonFinite);
}

#[test]
fn ill_posed_problems_are_invalid_not_a_panic() {
    // A lower bound above its upper bound.
    let mut ocp = seed_mpc(10, [0.0, 0.0, 0.0]);
    ocp.state_bounds.lower[0] = 5.0;
    assert_eq!(solve_mpc(&ocp).0, SolveStatus::InvalidProblem);
    // A horizon of 0, and one above the solver's capacity.
    let ocp = seed_mpc(0, [0.0, 0.0, 0.0]);
    assert_eq!(solve_mpc(&ocp).0, SolveStatus::InvalidProblem);
    let ocp = seed_mpc(30, [0.0, 0.0, 0.0]);
    assert_eq!(solve_mpc(&ocp).0, SolveStatus::InvalidProblem);
    // A solver of capacity 0 is a settings error.
    assert!(Solver::<3, 2>::new(0, 0, SolverSettings::default()).is_err());
}

#[test]
fn a_first_state_outside_the_state_bounds_is_infeasible() {
    // px = 5 with px <= 4: one step at 0.6 m/s cannot get back inside.
    let ocp = seed_mpc(10, [5.0, 0.0, 0.0]);
    let (status, took) = solve_mpc(&ocp);
    assert_eq!(status, SolveStatus::Infeasible, "took {took:?}");
    // The controller falls back (zero control: it has no converged plan) and says so.
    let mut mpc = Mpc::new(ocp, SolverSettings::default()).unwrap();
    let step = mpc.step([5.0, 0.0, 0.0]);
    assert!(step.fallback);
    assert!(step.control.iter().all(|v| v.is_finite()));
}

#[test]
fn a_goal_outside_the_bounds_is_a_scenario_error_and_a_solvable_problem() {
    let mut s = Scenario::builtin("seed").unwrap();
    s.goal = vec![5.0, 3.5, 0.0];
    let err = s.validate().unwrap_err();
    assert!(
        err.to_string().starts_with("goal[0]: 5 is outside [-4, 4]"),
        "{err}"
    );
    // The solver itself treats such a goal as a reference: it converges to the nearest
    // feasible plan, in bounded time.
    let mut ocp = seed_mpc(20, [3.9, 3.5, 0.0]);
    ocp.set_goal([5.0, 3.5, 0.0], [0.0, 0.0]);
    let mut solver = Solver::<3, 2>::new(20, 0, SolverSettings::default()).unwrap();
    solver.initialize_constant(&ocp, [3.9, 3.5, 0.0], [0.0, 0.0]);
    let info = solver.solve(&ocp);
    assert_eq!(info.status, SolveStatus::Converged);
    let last = solver.iterate().state(20);
    assert!(last[0] <= 4.0 + 1e-6 && last[0] > 3.99, "{last:?}");
}

#[test]
fn the_mhe_masks_a_bearing_at_zero_range_and_survives_nan_measurements() {
    let sensor = RangeBearing::default();
    let mut ocp =
        EstimationOcp::new(MODEL, sensor.clone(), &[1000.0, 38.0], [1000.0, 38.0]).unwrap();
    ocp.state_bounds = Bounds::new([-4.0, -4.0, -PI / 2.0], [4.0, 4.0, PI / 2.0]);
    let mut mhe = Mhe::new(ocp, 5, [0.0, 0.0, 0.0], SolverSettings::default()).unwrap();
    // At the sensor: zero range, a bearing with no value.
    mhe.push_first(&[0.0, 0.7]).unwrap();
    let mut x = [0.0, 0.0, 0.0];
    for k in 0..8 {
        let u = [0.3, 0.1];
        x = MODEL.step(&x, &u);
        let y = measure(&sensor, &x);
        mhe.push(u, &y).unwrap();
        let out = mhe.solve(None);
        assert!(out.estimate.iter().all(|v| v.is_finite()), "step {k}");
        assert_eq!(out.info.status, SolveStatus::Converged, "step {k}");
        if k < 5 {
            // Until the window slides past it, the first measurement's bearing is masked.
            assert_eq!(mhe.problem().mask(0), [true, false], "step {k}");
        }
    }
    assert!((mhe.estimate()[0] - x[0]).hypot(mhe.estimate()[1] - x[1]) < 1e-3);
    // A NaN range: the solve reports it and the estimate is the model prediction.
    let before = mhe.estimate();
    mhe.push([0.3, 0.1], &[f64::NAN, 0.2]).unwrap();
    let out = mhe.solve(None);
    assert_eq!(out.info.status, SolveStatus::NonFinite);
    assert!(out.fallback);
    assert_eq!(out.estimate, MODEL.step(&before, &[0.3, 0.1]));
}

/// The seed scenario with shorter horizons (quick in a debug build) and a goal tolerance
/// of 2 cm: the seed's 5 mm asks the estimate, not the robot, to settle, and a 10-step MHE
/// window without an arrival cost lets the heading estimate wander once the robot stops.
fn quick_seed() -> Scenario {
    let mut s = Scenario::builtin("seed").unwrap();
    s.mpc.horizon = 15;
    s.estimator.horizon = 10;
    s.goal_tolerance = 0.02;
    s
}

/// Frees the estimator's heading (the seed bounds it to [-pi/2, pi/2], which a goal
/// heading of pi would break).
fn free_heading(s: &mut Scenario) {
    s.estimator.state_lower[2] = f64::NEG_INFINITY;
    s.estimator.state_upper[2] = f64::INFINITY;
}

fn run_ok(s: &Scenario, seed: u64) -> RunOutput {
    s.validate().unwrap();
    let out = run(
        s,
        &mut s.noise_source(seed).unwrap(),
        &LoopSettings::default(),
    )
    .unwrap();
    for st in &out.steps {
        let all = st
            .truth
            .iter()
            .chain(&st.estimate)
            .chain(&st.measurement)
            .chain(&st.control_commanded)
            .chain(st.predicted.iter().flatten());
        for v in all {
            assert!(v.is_finite(), "step {}: {st:?}", st.step);
        }
    }
    assert!(out.summary.rmse.iter().all(|v| v.is_finite()));
    out
}

fn describe(out: &RunOutput) -> String {
    format!(
        "{:?}; final truth {:?}, final estimate {:?}",
        out.summary, out.final_truth, out.final_estimate
    )
}

#[test]
fn a_start_exactly_at_the_sensor_reaches_the_goal() {
    for (kind, startup) in [
        (EstimatorKind::Mhe, Startup::Seed),
        (EstimatorKind::Mhe, Startup::Growing),
        (EstimatorKind::Ekf, Startup::Growing),
    ] {
        let mut s = quick_seed();
        assert_eq!(s.start, [0.0, 0.0, 0.0]);
        s.estimator.kind = kind;
        s.estimator.startup = startup;
        let out = run_ok(&s, 11);
        // The first measurement is at zero range: its bearing carries nothing.
        // (The simulated range at the origin is the model's smoothed 5e-7 m, not 0.)
        assert!(out.steps[0].measurement[0] < 1e-6);
        assert!(
            out.summary.reached_goal,
            "{kind:?} {startup:?}: {}",
            describe(&out)
        );
        assert!(
            out.summary.final_truth_distance < 0.1,
            "{kind:?} {startup:?}: {}",
            describe(&out)
        );
    }
}

#[test]
fn a_goal_heading_of_pi_is_reached_from_minus_pi_without_a_turn() {
    for kind in [EstimatorKind::Mhe, EstimatorKind::Ekf] {
        let mut s = quick_seed();
        free_heading(&mut s);
        s.estimator.kind = kind;
        s.estimator.startup = Startup::Growing;
        // Facing -x, the goal 1.5 m ahead with the heading written the other way round.
        s.start = vec![3.0, 1.0, -PI];
        s.goal = vec![1.5, 1.0, PI];
        let out = run_ok(&s, 5);
        assert!(out.summary.reached_goal, "{kind:?}: {}", describe(&out));
        // -pi and pi are the same heading: the robot never turns around.
        let widest = out
            .steps
            .iter()
            .map(|st| (st.truth[2] + PI).abs())
            .fold(0.0, f64::max);
        assert!(widest < 1.0, "{kind:?}: turned by {widest} rad");
        assert!(
            wrap_angle(out.final_truth[2] - PI).abs() < 0.2,
            "{}",
            describe(&out)
        );
        assert!(out.summary.final_truth_distance < 0.1, "{}", describe(&out));
    }
}

#[test]
fn a_goal_behind_the_sensor_is_reached() {
    for kind in [EstimatorKind::Mhe, EstimatorKind::Ekf] {
        let mut s = quick_seed();
        free_heading(&mut s);
        s.estimator.kind = kind;
        s.estimator.startup = Startup::Growing;
        // Behind the sensor, on the bearing's branch cut (bearing near +-pi): the seed's
        // atan(py / px) would put it in front, and the bearing noise wraps around.
        s.start = vec![0.5, 0.5, PI / 2.0];
        s.goal = vec![-2.0, 0.0, PI];
        let out = run_ok(&s, 9);
        assert!(out.summary.reached_goal, "{kind:?}: {}", describe(&out));
        assert!(
            out.summary.final_truth_distance < 0.1,
            "{kind:?}: {}",
            describe(&out)
        );
        let bearings: Vec<f64> = out.steps.iter().map(|st| st.measurement[1]).collect();
        assert!(
            bearings.iter().any(|b| *b > 3.0) || bearings.iter().any(|b| *b < -3.0),
            "the run must reach the branch cut"
        );
        assert!(out.final_truth[0] < -1.9, "{}", describe(&out));
    }
}

#[test]
fn reference_setters_refuse_wrong_sizes_instead_of_breaking_the_solver() {
    let mut ocp = seed_mpc(10, [0.0, 0.0, 0.0]);
    let err = ocp.set_control_ref(&[[0.0, 0.0]; 11]).unwrap_err();
    assert_eq!(err.to_string(), "control_ref: expected 10 entries, got 11");
    let err = ocp.set_state_ref(&[[0.0; 3]; 10]).unwrap_err();
    assert_eq!(err.to_string(), "state_ref: expected 11 entries, got 10");
    let err = ocp.set_reference_at(11, [0.0; 3], [0.0; 2]).unwrap_err();
    assert_eq!(err.to_string(), "stage 11 is beyond the horizon N = 10");
    // The last stage has no control: its control reference is ignored.
    ocp.set_reference_at(10, [1.0, 1.0, 0.0], [9.0, 9.0])
        .unwrap();
    assert_eq!(ocp.state_ref()[10], [1.0, 1.0, 0.0]);
    assert!(ocp.control_ref().iter().all(|u| *u == [0.0, 0.0]));
    // The problem still solves.
    assert_eq!(solve_mpc(&ocp).0, SolveStatus::Converged);
}

/// A problem of one's own, given to the controller through `RecedingProblem`: it keeps the
/// warm start (fewer iterations after the first step) like the built-in one.
#[test]
fn a_users_own_problem_gets_the_controllers_warm_start() {
    use recede::mpc::RecedingProblem;
    use recede::ocp::{Bounds, Ocp, ProblemDataError};

    /// Drive a double integrator to a reference position, with bounded force.
    struct Park {
        x0: [f64; 2],
        target: f64,
    }
    impl Ocp<2, 1> for Park {
        fn horizon(&self) -> usize {
            20
        }
        fn fixed_initial_state(&self) -> Option<[f64; 2]> {
            Some(self.x0)
        }
        fn dynamics<S: recede::model::Scalar>(&self, _k: usize, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
            [x[0] + x[1] * 0.1, x[1] + u[0] * 0.1]
        }
        fn stage_cost<S: recede::model::Scalar>(&self, _k: usize, x: &[S; 2], u: &[S; 1]) -> S {
            let e = x[0] - self.target;
            e * e + x[1] * x[1] * 0.1 + u[0] * u[0] * 0.01
        }
        fn terminal_cost<S: recede::model::Scalar>(&self, x: &[S; 2]) -> S {
            let e = x[0] - self.target;
            e * e * 10.0 + x[1] * x[1]
        }
        fn state_bounds(&self, _k: usize) -> Bounds<2> {
            Bounds::free()
        }
        fn control_bounds(&self, _k: usize) -> Bounds<1> {
            Bounds::new([-1.0], [1.0])
        }
    }
    impl RecedingProblem<2, 1> for Park {
        fn set_initial_state(&mut self, x: [f64; 2]) {
            self.x0 = x;
        }
        fn set_reference(
            &mut self,
            _k: usize,
            x: [f64; 2],
            _u: [f64; 1],
        ) -> Result<(), ProblemDataError> {
            self.target = x[0];
            Ok(())
        }
    }
    let mut mpc = Mpc::new(
        Park {
            x0: [0.0, 0.0],
            target: 0.0,
        },
        SolverSettings::default(),
    )
    .unwrap();
    mpc.set_reference(0, [1.0, 0.0], [0.0]).unwrap();
    let mut x = [0.0, 0.0];
    let mut iterations = Vec::new();
    for _ in 0..60 {
        let out = mpc.step(x);
        assert!(!out.fallback);
        assert!(out.control[0].abs() <= 1.0 + 1e-8);
        iterations.push(out.info.iterations);
        x = [x[0] + x[1] * 0.1, x[1] + out.control[0] * 0.1];
    }
    assert!((x[0] - 1.0).abs() < 0.02, "{x:?}");
    let later = iterations[1..].iter().copied().max().unwrap();
    assert!(
        later <= iterations[0],
        "warm starts take no more than the cold start: {iterations:?}"
    );
}
