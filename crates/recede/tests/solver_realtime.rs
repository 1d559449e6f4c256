//! The real-time iteration (`prepare_realtime`, `feedback`, `finish_realtime`) against
//! independent references: one iteration of the full solver at the same barrier parameter,
//! the sensitivity of converged solutions to the first state, the fully converged closed
//! loops of the pendulum swing-up and of the seed MPC; no allocation; statuses on failure.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/counting_alloc.rs"]
mod counting_alloc;
#[path = "common/seed_mpc.rs"]
mod seed_mpc;

use counting_alloc::allocations;
use recede::model::Discretized;
use recede::ocp::{CircleObstacle, Ocp, TrackingOcp};
use recede::solver::{HessianMode, RealTimeStep, SolveStatus, Solver, SolverSettings};

type Pendulum = TrackingOcp<Discretized<cart_pendulum::CartPendulum>, 4, 1>;

fn settings(hessian: HessianMode) -> SolverSettings {
    SolverSettings {
        hessian,
        ..SolverSettings::default()
    }
}

/// A pendulum solver converged at `x0`.
fn converged_pendulum(x0: [f64; 4], tolerance: f64) -> (Pendulum, Solver<4, 1>, [f64; 4]) {
    let mut ocp = cart_pendulum::swing_up();
    ocp.initial_state = x0;
    let s = SolverSettings {
        tolerance,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<4, 1>::new(ocp.horizon(), 0, s).expect("settings");
    solver.initialize_constant(&ocp, x0, [0.0]);
    let info = solver.solve(&ocp);
    assert_eq!(info.status, SolveStatus::Converged, "{info:?}");
    (ocp, solver, x0)
}

/// The state after `steps` steps of the converged swing-up loop from x0.
fn loop_state(steps: usize) -> [f64; 4] {
    let (mut ocp, mut solver, mut x) = converged_pendulum(cart_pendulum::X0, 1e-8);
    for _ in 0..steps {
        x = ocp.model.step(&x, &solver.iterate().control(0));
        solver.iterate_mut().shift(None);
        ocp.initial_state = x;
        assert!(solver.solve(&ocp).status.is_converged());
    }
    x
}

/// One real-time step against one iteration of the solver (same barrier parameter, the
/// line search's first trial point) from the shifted solution at `x0`: the same plan, and
/// when the whole step is taken the same first control.
fn one_iteration(x0: [f64; 4]) -> bool {
    let (mut ocp, mut solver, x0) = converged_pendulum(x0, 1e-8);
    let x1 = ocp.model.step(&x0, &solver.iterate().control(0));
    solver.iterate_mut().shift(None);
    ocp.initial_state = x1;
    // The warm solve's first barrier parameter, which it keeps for its first iteration.
    let mu = SolverSettings::default().warm_mu_init;
    let same = SolverSettings {
        realtime_mu: mu,
        ..SolverSettings::default()
    };
    solver.set_settings(same.clone()).expect("settings");
    let mut full = solver.clone();
    let one = SolverSettings {
        max_iterations: 1,
        ..same
    };
    full.set_settings(one).expect("settings");
    let info = full.solve(&ocp);
    assert_eq!(info.status, SolveStatus::MaxIterations, "{info:?}");
    // The same fixed barrier parameter, and the line search took its first trial point.
    assert_eq!(info.mu, mu);
    assert_eq!(info.line_search_trials, 1);

    solver.prepare_realtime(&ocp).expect("prepared");
    let u = solver.feedback(x1).expect("control");
    let step = solver.finish_realtime().expect("finished");
    let (a, b) = (solver.iterate(), full.iterate());
    let full_step = step.alpha_primal == 1.0;
    if full_step {
        assert!((u[0] - b.control(0)[0]).abs() <= 1e-12 * u[0].abs().max(1.0));
    }
    assert_eq!(a.control(0), u);
    for k in 1..ocp.horizon() {
        assert!(
            (a.control(k)[0] - b.control(k)[0]).abs() <= 1e-12 * 80.0,
            "u_{k}"
        );
    }
    for k in 0..=ocp.horizon() {
        for (p, q) in a.state(k).iter().zip(b.state(k)) {
            assert!((p - q).abs() <= 1e-12 * p.abs().max(1.0), "x_{k}");
        }
    }
    assert!(u[0].abs() < 80.0, "{u:?}");
    full_step
}

#[test]
fn at_the_prediction_the_step_is_one_iteration_of_the_solver() {
    // At the start of the swing-up (force bound active, the step cut below 1) and later.
    assert!(!one_iteration(cart_pendulum::X0));
    assert!(one_iteration(loop_state(40)));
}

/// The feedback's change of control for a change `d` of the measured state against the
/// change of the converged solutions' first control: the real-time iteration's feedback is
/// the tangent of the solution (the bounds inactive at this state).
#[test]
fn the_feedback_is_the_tangent_of_the_converged_solution() {
    let xa = loop_state(25);
    let (mut ocp, solver, _) = converged_pendulum(xa, 1e-10);
    let ua = solver.iterate().control(0)[0];
    assert!(ua.abs() < 60.0, "bounds inactive at the test state: {ua}");
    let dir = [1.0, -0.5, 2.0, 1.5];
    let h = 1e-4;
    let xd: [f64; 4] = std::array::from_fn(|i| xa[i] + h * dir[i]);
    let xd2: [f64; 4] = std::array::from_fn(|i| xa[i] + 2.0 * h * dir[i]);
    // The exact change: converged solves at xa + d.
    let (_, exact, _) = converged_pendulum(xd, 1e-10);
    let exact = exact.iterate().control(0)[0] - ua;

    // A barrier parameter near the converged solves' own, so that both are tangents of
    // (almost) the same solution.
    let mut solver = solver;
    let near = SolverSettings {
        realtime_mu: 1e-6,
        ..solver.settings().clone()
    };
    solver.set_settings(near).expect("settings");
    let mut rti = solver.clone();
    rti.prepare_realtime(&ocp).expect("prepared");
    let f0 = rti.feedback(xa).expect("control")[0];
    let f1 = rti.feedback(xd).expect("control")[0];
    let f2 = rti.feedback(xd2).expect("control")[0];
    // Linear in the measured state inside the bounds.
    assert!(
        ((f2 - f0) - 2.0 * (f1 - f0)).abs() <= 1e-9 * (f1 - f0).abs(),
        "{f0} {f1} {f2}"
    );
    // At the converged point the step is (almost) nothing, and the feedback is the tangent
    // (measured 3e-5 apart, and 2e-5 from the re-prepared control).
    assert!((f0 - ua).abs() < 1e-6, "{f0} vs {ua}");
    assert!(
        exact.abs() > 1e-3,
        "the state change moves the control: {exact}"
    );
    let tangent = f1 - f0;
    eprintln!(
        "tangent {tangent}, converged {exact}, re-prepared step from f0 {}",
        f0 - ua
    );
    assert!(
        (tangent - exact).abs() <= 1e-3 * exact.abs(),
        "feedback change {tangent} vs converged change {exact}"
    );
    // Re-prepared at the new state: the same control to second order.
    let mut again = solver.clone();
    ocp.initial_state = xd;
    again.prepare_realtime(&ocp).expect("prepared");
    let g1 = again.feedback(xd).expect("control")[0];
    eprintln!("re-prepared {g1}, fed back {f1}");
    assert!(
        (g1 - f1).abs() <= 1e-3 * exact.abs(),
        "re-prepared {g1} vs fed back {f1}"
    );
}

#[test]
fn a_large_state_change_is_cut_inside_the_bound() {
    let xa = [0.1, 0.2, -0.3, 0.5];
    let (ocp, mut solver, _) = converged_pendulum(xa, 1e-8);
    solver.prepare_realtime(&ocp).expect("prepared");
    let small = solver.feedback(xa).expect("control")[0];
    // Far enough that the linear feedback would leave the force bound, both ways.
    for sign in [1.0, -1.0] {
        let x: [f64; 4] = [xa[0], xa[1] + sign * 2.0, xa[2], xa[3]];
        let u = solver.feedback(x).expect("control")[0];
        assert!(u.abs() < 80.0 && u.abs() > 79.0, "{u} from {small}");
    }
}

/// One real-time iteration of a closed loop at the measured state `x`: after the first
/// step (`shifted`), the shifted plan's first state is the prediction it is prepared for.
fn real_time_step<F, const NX: usize, const NU: usize>(
    solver: &mut Solver<NX, NU>,
    ocp: &mut TrackingOcp<F, NX, NU>,
    x: [f64; NX],
    shifted: bool,
) -> ([f64; NU], RealTimeStep)
where
    TrackingOcp<F, NX, NU>: Ocp<NX, NU>,
{
    if shifted {
        ocp.initial_state = solver.iterate().state(0);
    }
    solver.prepare_realtime(ocp).expect("prepared");
    let u = solver.feedback(x).expect("control");
    (u, solver.finish_realtime().expect("finished"))
}

/// The closed-loop cost: the sum of the stage costs of the simulated states and controls.
fn pendulum_loop(hessian: HessianMode, real_time: bool) -> (f64, [f64; 4]) {
    let mut ocp = cart_pendulum::swing_up();
    let mut solver = Solver::<4, 1>::new(ocp.horizon(), 0, settings(hessian)).expect("settings");
    solver.initialize_constant(&ocp, cart_pendulum::X0, [0.0]);
    assert!(solver.solve(&ocp).status.is_converged());
    let mut x = cart_pendulum::X0;
    let mut cost = 0.0;
    for step in 0..100 {
        if step > 0 {
            solver.iterate_mut().shift(None);
        }
        let u = if real_time {
            let (u, done) = real_time_step(&mut solver, &mut ocp, x, step > 0);
            assert!(done.error.is_finite());
            u
        } else {
            ocp.initial_state = x;
            assert!(solver.solve(&ocp).status.is_usable());
            solver.iterate().control(0)
        };
        assert!(u[0].abs() < cart_pendulum::FORCE_MAX);
        cost += ocp.stage_cost(0, &x, &u);
        x = ocp.model.step(&x, &u);
    }
    (cost, x)
}

fn upright(x: &[f64; 4]) -> bool {
    let theta = x[1].sin().atan2(x[1].cos());
    theta.abs() < 0.05 && x[3].abs() < 0.1 && x[0].abs() < 0.1
}

#[test]
fn real_time_pendulum_swings_up_near_the_converged_cost() {
    for hessian in [HessianMode::Exact, HessianMode::GaussNewton] {
        let (full, x_full) = pendulum_loop(hessian, false);
        let (rti, x_rti) = pendulum_loop(hessian, true);
        assert!(upright(&x_full), "{hessian:?} {x_full:?}");
        assert!(upright(&x_rti), "{hessian:?} {x_rti:?}");
        eprintln!("{hessian:?}: converged loop cost {full}, real-time {rti}");
        // Measured 4e-5 apart with either Hessian (9e-8 with the barrier parameter at 1e-6).
        assert!(
            (rti - full).abs() <= 2e-4 * full,
            "{hessian:?}: real-time cost {rti} vs converged {full}"
        );
    }
}

/// A 150-step closed loop of the seed MPC (N = 30) from `start`, around `obstacles`:
/// its cost (the sum of the stage costs of the simulated states and controls), final
/// state, closest distance to the first obstacle and the real-time steps' primal step sizes.
fn seed_loop(
    start: [f64; 3],
    obstacles: &[CircleObstacle],
    real_time: bool,
) -> (f64, [f64; 3], f64, Vec<f64>) {
    let mut ocp = seed_mpc::seed_mpc(30);
    ocp.set_obstacles(obstacles).expect("obstacles");
    let s = SolverSettings::default();
    let mut solver = Solver::<3, 2>::new(30, ocp.num_path_constraints(), s).expect("settings");
    let mut x = start;
    ocp.initial_state = x;
    solver.initialize_constant(&ocp, x, [0.0; 2]);
    assert!(solver.solve(&ocp).status.is_usable());
    let (mut cost, mut closest, mut alphas) = (0.0, f64::INFINITY, Vec::new());
    for step in 0..150 {
        if step > 0 {
            solver.iterate_mut().shift(None);
        }
        let u = if real_time {
            let (u, done) = real_time_step(&mut solver, &mut ocp, x, step > 0);
            alphas.push(done.alpha_primal);
            u
        } else {
            ocp.initial_state = x;
            assert!(solver.solve(&ocp).status.is_usable());
            solver.iterate().control(0)
        };
        cost += ocp.stage_cost(0, &x, &u);
        x = ocp.model.step(&x, &u);
        if let Some(o) = obstacles.first() {
            closest = closest.min(((x[0] - o.x).powi(2) + (x[1] - o.y).powi(2)).sqrt());
        }
    }
    (cost, x, closest, alphas)
}

/// Distance of the seed robot to its goal.
fn to_goal(x: [f64; 3]) -> f64 {
    ((x[0] - 3.5).powi(2) + (x[1] - 3.5).powi(2)).sqrt()
}

#[test]
fn real_time_seed_mpc_reaches_the_goal_near_the_converged_cost() {
    let (full, x_full, _, _) = seed_loop([0.0; 3], &[], false);
    let (rti, x_rti, _, _) = seed_loop([0.0; 3], &[], true);
    eprintln!("seed: converged loop cost {full}, real-time {rti}, {x_full:?} {x_rti:?}");
    assert!(to_goal(x_full) < 0.05, "{x_full:?}");
    assert!(to_goal(x_rti) < 0.05, "{x_rti:?}");
    // Measured 0.05 % above (0.7 % with the barrier parameter at 1e-6).
    assert!(
        (rti - full).abs() <= 2e-3 * full,
        "real-time cost {rti} vs converged {full}"
    );
}

/// The seed MPC around a round obstacle on the straight line to the goal (an elastic path
/// constraint): the real-time loop keeps the clearance (to the first order of its one
/// Newton step) and reaches the goal like the converged loop.
#[test]
fn real_time_seed_mpc_goes_around_an_obstacle() {
    let obstacle = CircleObstacle {
        x: 1.75,
        y: 1.75,
        clearance: 0.5,
    };
    // Start off the line, so the way around is not a tie.
    let start = [0.0, 0.2, 0.0];
    let (full, x_full, near_full, _) = seed_loop(start, &[obstacle], false);
    let (rti, x_rti, near_rti, mut alphas) = seed_loop(start, &[obstacle], true);
    eprintln!(
        "obstacle: converged loop cost {full}, closest {near_full}, {x_full:?}; real-time {rti}, closest {near_rti}, {x_rti:?}"
    );
    assert!(to_goal(x_full) < 0.05, "{x_full:?}");
    assert!(to_goal(x_rti) < 0.05, "{x_rti:?}");
    // Measured 0.508 and 0.4 % above the converged loop's cost.
    assert!(near_full >= 0.5 - 1e-6, "{near_full}");
    assert!(near_rti >= 0.5 - 1e-3, "{near_rti}");
    assert!(
        (rti - full).abs() <= 0.01 * full,
        "real-time cost {rti} vs converged {full}"
    );
    // The barrier parameter keeps the steps long near the constraint.
    alphas.sort_by(f64::total_cmp);
    assert!(alphas[alphas.len() / 2] > 0.5, "{alphas:?}");
}

#[test]
fn real_time_steps_allocate_nothing() {
    let (mut ocp, mut solver, x0) = converged_pendulum(cart_pendulum::X0, 1e-8);
    let mut x = x0;
    for step in 0..10 {
        if step > 0 {
            solver.iterate_mut().shift(None);
            ocp.initial_state = solver.iterate().state(0);
        }
        let mut u = [0.0];
        let count = allocations(|| {
            solver.prepare_realtime(&ocp).expect("prepared");
            u = solver.feedback(x).expect("control");
            solver.finish_realtime().expect("finished");
        });
        assert_eq!(count, 0, "allocations in real-time step {step}");
        x = ocp.model.step(&x, &u);
    }
}

#[test]
fn failures_are_statuses_with_a_fallback() {
    let (mut ocp, mut solver, x0) = converged_pendulum(cart_pendulum::X0, 1e-8);
    // Nothing prepared yet (a solve forgets any preparation).
    assert_eq!(solver.feedback(x0), Err(SolveStatus::InvalidProblem));
    assert_eq!(solver.finish_realtime(), Err(SolveStatus::InvalidProblem));
    solver.prepare_realtime(&ocp).expect("prepared");
    assert_eq!(solver.finish_realtime(), Err(SolveStatus::InvalidProblem));
    // A non-finite measurement: a status, and the plan's first control to fall back on.
    solver.prepare_realtime(&ocp).expect("prepared");
    assert_eq!(
        solver.feedback([f64::NAN, 0.0, 0.0, 0.0]),
        Err(SolveStatus::NonFinite)
    );
    assert_eq!(solver.finish_realtime(), Err(SolveStatus::InvalidProblem));
    let fallback = solver.iterate().control(0)[0];
    assert!(fallback.is_finite() && fallback.abs() < 80.0);
    // After a solve the preparation is gone.
    solver.prepare_realtime(&ocp).expect("prepared");
    let _ = solver.solve(&ocp);
    assert_eq!(solver.feedback(x0), Err(SolveStatus::InvalidProblem));
    // A non-finite predicted state, or a non-finite plan.
    ocp.initial_state = [0.0, f64::INFINITY, 0.0, 0.0];
    assert_eq!(solver.prepare_realtime(&ocp), Err(SolveStatus::NonFinite));
    assert_eq!(solver.feedback(x0), Err(SolveStatus::InvalidProblem));
    ocp.initial_state = x0;
    solver.iterate_mut().set_state(5, [f64::NAN; 4]);
    assert_eq!(solver.prepare_realtime(&ocp), Err(SolveStatus::NonFinite));
    // A problem that does not fit the solver.
    let mut small = Solver::<4, 1>::new(5, 0, SolverSettings::default()).expect("settings");
    assert_eq!(
        small.prepare_realtime(&ocp),
        Err(SolveStatus::InvalidProblem)
    );
}

#[test]
fn the_counting_allocator_sees_an_allocation() {
    // Without this the zero counts above would pass with an allocator that counts nothing.
    let count = allocations(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert!(count >= 1, "{count}");
}
