//! A cold start forgets everything a previous solve learned: repeated cold solves of the
//! same problem are identical, iteration for iteration and bit for bit.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;

use recede::model::{Discretized, Integrator, Unicycle};
use recede::ocp::{Bounds, Ocp, TrackingOcp};
use recede::solver::{SolveInfo, SolveStatus, Solver, SolverSettings};

fn cold<P: Ocp<NX, NU>, const NX: usize, const NU: usize>(
    solver: &mut Solver<NX, NU>,
    problem: &P,
    x: [f64; NX],
) -> (SolveInfo, Vec<[f64; NU]>, Vec<[f64; NX]>) {
    solver.initialize_constant(problem, x, [0.0; NU]);
    let info = solver.solve(problem);
    let n = problem.horizon();
    let it = solver.iterate();
    (
        info,
        (0..n).map(|k| it.control(k)).collect(),
        (0..=n).map(|k| it.state(k)).collect(),
    )
}

fn assert_identical<P: Ocp<NX, NU>, const NX: usize, const NU: usize>(
    problem: &P,
    x: [f64; NX],
    settings: SolverSettings,
) {
    let mut solver = Solver::<NX, NU>::new(problem.horizon(), 0, settings).expect("settings");
    let (first, u1, x1) = cold(&mut solver, problem, x);
    assert_eq!(first.status, SolveStatus::Converged, "{first:?}");
    for _ in 0..3 {
        let (again, u2, x2) = cold(&mut solver, problem, x);
        assert_eq!(again.status, first.status);
        assert_eq!(again.iterations, first.iterations);
        assert_eq!(again.factorizations, first.factorizations);
        assert_eq!(again.regularization, first.regularization);
        assert_eq!(again.objective.to_bits(), first.objective.to_bits());
        assert_eq!(u1, u2);
        assert_eq!(x1, x2);
    }
}

#[test]
fn repeated_cold_pendulum_swing_ups_are_identical() {
    // Without the cost-Hessian fallback the swing-up needs regularisation (an indefinite
    // Hessian far from the solution), so a remembered regularisation would change the
    // next cold solve.
    let ocp = cart_pendulum::swing_up();
    let regularised = SolverSettings {
        cost_hessian_fallback: false,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<4, 1>::new(ocp.horizon(), 0, regularised.clone()).expect("settings");
    let (first, _, _) = cold(&mut solver, &ocp, cart_pendulum::X0);
    assert!(first.regularization > 0.0, "{first:?}");
    assert_identical(&ocp, cart_pendulum::X0, regularised);
    assert_identical(&ocp, cart_pendulum::X0, SolverSettings::default());
}

#[test]
fn repeated_cold_unicycle_solves_are_identical() {
    let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let mut ocp = TrackingOcp::new(
        model,
        30,
        [3.5, 3.5, 0.0],
        [0.0, 0.0],
        [1.0, 5.0, 0.5],
        [0.05, 0.05],
    );
    ocp.control_bounds = Bounds::new([-0.6, -0.785], [0.6, 0.785]);
    assert_identical(&ocp, [0.0; 3], SolverSettings::default());
}
