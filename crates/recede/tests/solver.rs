//! The solver on problems with known answers: a linear-quadratic problem checked against an
//! independent dense KKT solve and the discrete algebraic Riccati equation, warm starts,
//! and every status reachable.

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use recede::model::{lift, Discretized, Integrator, Scalar, Unicycle};
use recede::ocp::{Bounds, CostDerivatives, Ocp, TrackingOcp};
use recede::solver::{HessianMode, SolveStatus, Solver, SolverSettings};
use std::time::Duration;

/// A double integrator `x+ = A x + B u` with cost `sum x'Qx + u'Ru + x_N' Qf x_N`.
#[derive(Clone)]
struct DoubleIntegrator {
    n: usize,
    x0: [f64; 2],
    dt: f64,
    q: [f64; 2],
    r: f64,
    qf: [f64; 2],
    u_bounds: Bounds<1>,
    x_bounds: Bounds<2>,
    /// Deliberately wrong cost derivatives (to reach `Stalled`).
    lie: bool,
    /// The cost becomes NaN away from the start (to reach `NonFinite`).
    nan_cost: bool,
}

impl DoubleIntegrator {
    fn new(n: usize, x0: [f64; 2]) -> Self {
        Self {
            n,
            x0,
            dt: 0.1,
            q: [1.0, 0.5],
            r: 0.1,
            qf: [2.0, 1.0],
            u_bounds: Bounds::free(),
            x_bounds: Bounds::free(),
            lie: false,
            nan_cost: false,
        }
    }
    fn a(&self) -> Matrix2<f64> {
        Matrix2::new(1.0, self.dt, 0.0, 1.0)
    }
    fn b(&self) -> Vector2<f64> {
        Vector2::new(0.5 * self.dt * self.dt, self.dt)
    }
}

impl Ocp<2, 1> for DoubleIntegrator {
    fn horizon(&self) -> usize {
        self.n
    }
    fn fixed_initial_state(&self) -> Option<[f64; 2]> {
        Some(self.x0)
    }
    fn dynamics<S: Scalar>(&self, _k: usize, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        let dt = self.dt;
        [x[0] + x[1] * dt + u[0] * (0.5 * dt * dt), x[1] + u[0] * dt]
    }
    fn stage_cost<S: Scalar>(&self, _k: usize, x: &[S; 2], u: &[S; 1]) -> S {
        let c = x[0] * x[0] * self.q[0] + x[1] * x[1] * self.q[1] + u[0] * u[0] * self.r;
        if self.nan_cost && x[0].re() > self.x0[0] + 1e-3 {
            c + lift::<S>(f64::NAN)
        } else {
            c
        }
    }
    fn terminal_cost<S: Scalar>(&self, x: &[S; 2]) -> S {
        x[0] * x[0] * self.qf[0] + x[1] * x[1] * self.qf[1]
    }
    fn state_bounds(&self, _k: usize) -> Bounds<2> {
        self.x_bounds
    }
    fn control_bounds(&self, _k: usize) -> Bounds<1> {
        self.u_bounds
    }
    fn stage_cost_derivatives(
        &self,
        _k: usize,
        x: &[f64; 2],
        u: &[f64; 1],
        out: &mut CostDerivatives<2, 1>,
    ) -> bool {
        if !self.lie {
            return false;
        }
        // Gradient with the wrong sign: every Newton step climbs.
        out.value = self.stage_cost(0, x, u);
        out.grad_x = -Vector2::new(2.0 * self.q[0] * x[0], 2.0 * self.q[1] * x[1]);
        out.grad_u[0] = -2.0 * self.r * u[0];
        out.hessian.xx = Matrix2::new(2.0 * self.q[0], 0.0, 0.0, 2.0 * self.q[1]);
        out.hessian.uu[(0, 0)] = 2.0 * self.r;
        true
    }
}

fn solve(
    p: &DoubleIntegrator,
    settings: SolverSettings,
) -> (Solver<2, 1>, recede::solver::SolveInfo) {
    let mut solver = Solver::<2, 1>::new(p.n, 0, settings).unwrap();
    solver.initialize_constant(p, p.x0, [0.0]);
    let info = solver.solve(p);
    (solver, info)
}

/// The LQ optimum from one dense solve of the KKT system (an independent method).
fn dense_lq(p: &DoubleIntegrator) -> (Vec<[f64; 2]>, Vec<f64>) {
    let n = p.n;
    // Variables: x_0..x_N (2 each), u_0..u_{N-1}; constraints: x_0 = x0, dynamics.
    let nv = 2 * (n + 1) + n;
    let nc = 2 * (n + 1);
    let xi = |k: usize| 2 * k;
    let ui = |k: usize| 2 * (n + 1) + k;
    let mut h = DMatrix::<f64>::zeros(nv, nv);
    let mut a = DMatrix::<f64>::zeros(nc, nv);
    let mut b = DVector::<f64>::zeros(nc);
    for k in 0..=n {
        let q = if k < n { p.q } else { p.qf };
        h[(xi(k), xi(k))] = 2.0 * q[0];
        h[(xi(k) + 1, xi(k) + 1)] = 2.0 * q[1];
    }
    for k in 0..n {
        h[(ui(k), ui(k))] = 2.0 * p.r;
    }
    a[(0, 0)] = 1.0;
    a[(1, 1)] = 1.0;
    b[0] = p.x0[0];
    b[1] = p.x0[1];
    let (am, bm) = (p.a(), p.b());
    for k in 0..n {
        for i in 0..2 {
            let row = 2 + 2 * k + i;
            for j in 0..2 {
                a[(row, xi(k) + j)] = am[(i, j)];
            }
            a[(row, ui(k))] = bm[i];
            a[(row, xi(k + 1) + i)] = -1.0;
        }
    }
    let mut kkt = DMatrix::<f64>::zeros(nv + nc, nv + nc);
    kkt.view_mut((0, 0), (nv, nv)).copy_from(&h);
    kkt.view_mut((0, nv), (nv, nc)).copy_from(&a.transpose());
    kkt.view_mut((nv, 0), (nc, nv)).copy_from(&a);
    let mut rhs = DVector::<f64>::zeros(nv + nc);
    rhs.rows_mut(nv, nc).copy_from(&b);
    let sol = kkt.lu().solve(&rhs).expect("KKT matrix is nonsingular");
    let xs = (0..=n).map(|k| [sol[xi(k)], sol[xi(k) + 1]]).collect();
    let us = (0..n).map(|k| sol[ui(k)]).collect();
    (xs, us)
}

#[test]
fn linear_quadratic_problem_matches_a_dense_kkt_solve() {
    let p = DoubleIntegrator::new(40, [1.0, -0.5]);
    let (solver, info) = solve(&p, SolverSettings::default());
    assert_eq!(info.status, SolveStatus::Converged);
    // A convex QP without inequalities: Newton's method converges in one step.
    assert!(info.iterations <= 2, "{info:?}");
    let (xs, us) = dense_lq(&p);
    for (k, x) in solver.iterate().states().enumerate() {
        assert!(
            (x[0] - xs[k][0]).abs() < 1e-10 && (x[1] - xs[k][1]).abs() < 1e-10,
            "x[{k}]"
        );
    }
    for (k, u) in solver.iterate().controls().enumerate() {
        assert!(
            (u[0] - us[k]).abs() < 1e-10,
            "u[{k}]: {} vs {}",
            u[0],
            us[k]
        );
    }
}

#[test]
fn long_horizon_first_control_is_the_dare_feedback() {
    // Infinite-horizon LQR: iterate the Riccati map to its fixed point P, then
    // K = (R + B'PB)^-1 B'PA and u_0 = -K x_0. Cost weights are doubled (r'Wr, no 1/2).
    let mut p = DoubleIntegrator::new(400, [0.7, 0.3]);
    let (a, b) = (p.a(), p.b());
    let q = Matrix2::new(2.0 * p.q[0], 0.0, 0.0, 2.0 * p.q[1]);
    let r = 2.0 * p.r;
    let mut pm = q;
    for _ in 0..20_000 {
        let bpb = r + (b.transpose() * pm * b)[(0, 0)];
        let k = (b.transpose() * pm * a) / bpb;
        pm = q + a.transpose() * pm * a - (a.transpose() * pm * b) * k;
    }
    let k = (b.transpose() * pm * a) / (r + (b.transpose() * pm * b)[(0, 0)]);
    p.qf = [pm[(0, 0)] / 2.0, pm[(1, 1)] / 2.0];
    let (solver, info) = solve(&p, SolverSettings::default());
    assert_eq!(info.status, SolveStatus::Converged);
    let u0 = solver.iterate().control(0)[0];
    let expected = -(k * Vector2::new(p.x0[0], p.x0[1]))[0];
    assert!((u0 - expected).abs() < 1e-8, "{u0} vs {expected}");
}

#[test]
fn active_bounds_are_respected_and_met() {
    let mut p = DoubleIntegrator::new(30, [1.0, 0.0]);
    p.u_bounds = Bounds::new([-0.3], [0.3]);
    let (solver, info) = solve(&p, SolverSettings::default());
    assert_eq!(info.status, SolveStatus::Converged);
    let u0 = solver.iterate().control(0)[0];
    assert!((-0.3 - 1e-9..=0.3 + 1e-9).contains(&u0));
    assert!(
        (u0 + 0.3).abs() < 1e-7,
        "the bound is active at the start: {u0}"
    );
    assert!(info.kkt.complementarity < 1e-7);
}

fn seed_mpc(x0: [f64; 3]) -> TrackingOcp<Discretized<Unicycle>, 3, 2> {
    let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let mut ocp = TrackingOcp::new(
        model,
        30,
        [3.5, 3.5, 0.0],
        [0.0, 0.0],
        [1.0, 5.0, 0.5],
        [0.05, 0.05],
    );
    ocp.state_bounds = Bounds::new([-4.0, -4.0, f64::NEG_INFINITY], [4.0, 4.0, f64::INFINITY]);
    ocp.control_bounds = Bounds::new(
        [-0.6, -std::f64::consts::FRAC_PI_4],
        [0.6, std::f64::consts::FRAC_PI_4],
    );
    ocp.initial_state = x0;
    ocp
}

#[test]
fn warm_start_reaches_the_same_optimum_in_fewer_iterations() {
    let mut ocp = seed_mpc([0.0, 0.0, 0.0]);
    let mut solver = Solver::<3, 2>::new(30, 0, SolverSettings::default()).unwrap();
    solver.initialize_constant(&ocp, ocp.initial_state, [0.0; 2]);
    assert!(solver.solve(&ocp).status.is_converged());
    // The next sample: the plan's second state, shifted warm start.
    let next = solver.iterate().state(1);
    ocp.initial_state = next;
    solver.iterate_mut().shift(None);
    let warm = solver.solve(&ocp);
    let warm_u: Vec<[f64; 2]> = solver.iterate().controls().collect();

    let mut cold_solver = Solver::<3, 2>::new(30, 0, SolverSettings::default()).unwrap();
    cold_solver.initialize_constant(&ocp, next, [0.0; 2]);
    let cold = cold_solver.solve(&ocp);
    assert!(warm.status.is_converged() && cold.status.is_converged());
    assert!(
        warm.iterations < cold.iterations,
        "warm {} vs cold {}",
        warm.iterations,
        cold.iterations
    );
    for (a, b) in warm_u.iter().zip(cold_solver.iterate().controls()) {
        assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6);
    }
    assert!((warm.objective - cold.objective).abs() < 1e-8 * cold.objective);
}

#[test]
fn gauss_newton_mode_converges_on_the_tracking_problem_near_the_goal() {
    // Gauss-Newton drops the dynamics' curvature, which the costates weight: near the goal
    // they are small and it converges; far away it crawls (linear convergence).
    let ocp = seed_mpc([3.2, 3.3, 0.1]);
    let settings = SolverSettings {
        hessian: HessianMode::GaussNewton,
        tolerance: 1e-6,
        max_iterations: 500,
        ..SolverSettings::default()
    };
    let mut gn = Solver::<3, 2>::new(30, 0, settings).unwrap();
    gn.initialize_constant(&ocp, ocp.initial_state, [0.0; 2]);
    let gi = gn.solve(&ocp);
    let mut exact = Solver::<3, 2>::new(30, 0, SolverSettings::default()).unwrap();
    exact.initialize_constant(&ocp, ocp.initial_state, [0.0; 2]);
    let ei = exact.solve(&ocp);
    assert!(
        gi.status.is_converged() && ei.status.is_converged(),
        "{gi:?}"
    );
    assert!((gi.objective - ei.objective).abs() < 1e-6 * ei.objective);
}

#[test]
fn iteration_limit_is_a_status() {
    let ocp = seed_mpc([0.0, 0.0, 0.0]);
    let settings = SolverSettings {
        max_iterations: 2,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<3, 2>::new(30, 0, settings).unwrap();
    solver.initialize_constant(&ocp, ocp.initial_state, [0.0; 2]);
    let info = solver.solve(&ocp);
    assert_eq!(info.status, SolveStatus::MaxIterations);
    assert_eq!(info.iterations, 2);
}

#[test]
fn time_limit_is_a_status() {
    let ocp = seed_mpc([0.0, 0.0, 0.0]);
    let settings = SolverSettings {
        time_limit: Some(Duration::from_nanos(1)),
        ..SolverSettings::default()
    };
    let mut solver = Solver::<3, 2>::new(30, 0, settings).unwrap();
    solver.initialize_constant(&ocp, ocp.initial_state, [0.0; 2]);
    assert_eq!(solver.solve(&ocp).status, SolveStatus::TimeLimit);
}

#[test]
fn a_fixed_first_state_outside_the_bounds_is_infeasible() {
    // px = 4.5 with px <= 4: x_1 can move at most 0.06 m, so the bounds cannot hold.
    let ocp = seed_mpc([4.5, 0.0, 0.0]);
    let mut solver = Solver::<3, 2>::new(30, 0, SolverSettings::default()).unwrap();
    solver.initialize_constant(&ocp, ocp.initial_state, [0.0; 2]);
    let info = solver.solve(&ocp);
    assert_eq!(info.status, SolveStatus::Infeasible, "{info:?}");
    assert!(info.kkt.feasibility > 1e-3);
}

#[test]
fn wrong_derivatives_leave_the_solver_stalled_not_hanging() {
    let mut p = DoubleIntegrator::new(10, [1.0, 0.0]);
    p.lie = true;
    let (_, info) = solve(&p, SolverSettings::default());
    assert_eq!(info.status, SolveStatus::Stalled, "{info:?}");
    assert!(info.iterations < 50);
}

#[test]
fn non_finite_data_and_evaluations_are_a_status() {
    let mut p = DoubleIntegrator::new(10, [f64::NAN, 0.0]);
    assert_eq!(
        solve(&p, SolverSettings::default()).1.status,
        SolveStatus::NonFinite
    );
    p.x0 = [f64::INFINITY, 0.0];
    assert_eq!(
        solve(&p, SolverSettings::default()).1.status,
        SolveStatus::NonFinite
    );
    p.x0 = [1.0, 0.0];
    p.u_bounds = Bounds::new([f64::NAN], [1.0]);
    assert_eq!(
        solve(&p, SolverSettings::default()).1.status,
        SolveStatus::NonFinite
    );
    // A cost that turns NaN along the way: the line search rejects such points, and a
    // start where it is NaN is reported.
    let mut p = DoubleIntegrator::new(10, [-1.0, 2.0]);
    p.nan_cost = true;
    let (_, info) = solve(&p, SolverSettings::default());
    assert!(!info.status.is_converged(), "{info:?}");
    assert!(
        info.objective.is_finite(),
        "no NaN point is ever accepted: {info:?}"
    );
}

#[test]
fn problems_that_do_not_fit_are_invalid() {
    let p = DoubleIntegrator::new(10, [1.0, 0.0]);
    let mut small = Solver::<2, 1>::new(5, 0, SolverSettings::default()).unwrap();
    assert_eq!(small.solve(&p).status, SolveStatus::InvalidProblem);
    let mut p = DoubleIntegrator::new(10, [1.0, 0.0]);
    p.u_bounds = Bounds::new([1.0], [-1.0]);
    assert_eq!(
        solve(&p, SolverSettings::default()).1.status,
        SolveStatus::InvalidProblem
    );
}

#[test]
fn invalid_settings_are_errors() {
    for bad in [
        SolverSettings {
            tolerance: 0.0,
            ..SolverSettings::default()
        },
        SolverSettings {
            tolerance: f64::NAN,
            ..SolverSettings::default()
        },
        SolverSettings {
            max_iterations: 0,
            ..SolverSettings::default()
        },
        SolverSettings {
            mu_init: -1.0,
            ..SolverSettings::default()
        },
        SolverSettings {
            time_limit: Some(Duration::ZERO),
            ..SolverSettings::default()
        },
    ] {
        let err = Solver::<2, 1>::new(5, 0, bad).unwrap_err();
        assert!(!err.to_string().is_empty());
    }
    assert!(Solver::<2, 1>::new(0, 0, SolverSettings::default()).is_err());
    assert!(Solver::<2, 1>::new(5, 17, SolverSettings::default()).is_err());
}

#[test]
fn a_tolerance_below_floating_point_precision_ends_acceptable() {
    let mut p = DoubleIntegrator::new(30, [1.0, 0.0]);
    p.u_bounds = Bounds::new([-0.3], [0.3]);
    let settings = SolverSettings {
        tolerance: 1e-18,
        ..SolverSettings::default()
    };
    let (_, info) = solve(&p, settings);
    assert_eq!(info.status, SolveStatus::Acceptable, "{info:?}");
    assert!(info.status.is_usable() && !info.status.is_converged());
    assert!(
        info.kkt.stationarity < 1e-9 && info.kkt.complementarity < 1e-9,
        "{info:?}"
    );
}

/// Noise pushed the robot 3 mm into the keep-out circle of an obstacle (a state from the
/// obstacle scenario's closed loop). With hard constraints the interior point gets stuck
/// and the MPC would fall back; the elastic constraints return the least-violating plan
/// (about 3 mm deep at the next node, as deep as the robot already is, whatever the
/// penalty: no plan does better),
/// which is out of the circle a few steps later.
#[test]
fn elastic_path_constraints_recover_from_a_start_inside_an_obstacle() {
    use recede::ocp::CircleObstacle;
    let model = Discretized::new(Unicycle, 0.2, Integrator::Euler);
    let mut ocp = TrackingOcp::new(
        model,
        14,
        [1.5, 1.5, 0.0],
        [0.0, 0.0],
        [1.0, 5.0, 0.1],
        [0.5, 0.05],
    );
    ocp.state_bounds = Bounds::new([-2.0, -2.0, f64::NEG_INFINITY], [2.0, 2.0, f64::INFINITY]);
    ocp.control_bounds = Bounds::new(
        [-0.6, -std::f64::consts::FRAC_PI_4],
        [0.6, std::f64::consts::FRAC_PI_4],
    );
    let obstacle = CircleObstacle {
        x: 0.5,
        y: 0.5,
        clearance: 0.3,
    };
    ocp.set_obstacles(&[obstacle]).unwrap();
    ocp.initial_state = [0.6709594608282072, 0.2574099228789783, 0.7894464129774083];
    assert!(obstacle.distance(ocp.initial_state[0], ocp.initial_state[1]) < 0.0);

    let solve_with = |penalty: f64| {
        let settings = SolverSettings {
            path_penalty: penalty,
            ..SolverSettings::default()
        };
        let mut solver = Solver::<3, 2>::new(14, 1, settings).unwrap();
        solver.initialize_constant(&ocp, ocp.initial_state, [0.0; 2]);
        let info = solver.solve(&ocp);
        (solver, info)
    };
    let (_, hard) = solve_with(f64::INFINITY);
    assert!(!hard.status.is_usable(), "hard constraints: {hard:?}");

    let initial_violation = obstacle.constraint(ocp.initial_state[0], ocp.initial_state[1]);
    let mut violations = Vec::new();
    for penalty in [1e4, 1e6] {
        let (solver, soft) = solve_with(penalty);
        assert_eq!(soft.status, SolveStatus::Converged, "{soft:?}");
        // No control moves the next node out (the heading is fixed for one step): it stays
        // about as deep as the robot already is.
        assert!(
            soft.kkt.path_violation < 1.02 * initial_violation,
            "{soft:?}"
        );
        violations.push(soft.kkt.path_violation);
        for (k, x) in solver.iterate().states().enumerate().skip(3) {
            assert!(
                obstacle.distance(x[0], x[1]) > -1e-6,
                "x[{k}] = {x:?} inside the keep-out circle"
            );
        }
    }
    // An exact penalty: the violation is the least possible one, not a price paid.
    assert!(
        (violations[0] - violations[1]).abs() < 1e-9,
        "{violations:?}"
    );
}
