//! Iteration counts of cold solves far from the solution: with the cost-Hessian fallback
//! (the default), the seed MPC with N = 300 converges in about 30 iterations instead of
//! 80 (IPOPT: 81), at the same optimum as CasADi + IPOPT.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/seed_mpc.rs"]
mod seed_mpc;

use recede::ocp::Ocp;
use recede::solver::{SolveInfo, SolveStatus, Solver, SolverSettings};
use seed_mpc::seed_mpc;

fn cold<P: Ocp<NX, NU>, const NX: usize, const NU: usize>(
    ocp: &P,
    x: [f64; NX],
    fallback: bool,
) -> SolveInfo {
    let settings = SolverSettings {
        cost_hessian_fallback: fallback,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<NX, NU>::new(ocp.horizon(), 0, settings).expect("settings");
    solver.initialize_constant(ocp, x, [0.0; NU]);
    solver.solve(ocp)
}

#[test]
fn the_fallback_cuts_the_cold_n300_seed_mpc_to_about_30_iterations() {
    let ocp = seed_mpc(300);
    let with = cold(&ocp, [0.0; 3], true);
    let without = cold(&ocp, [0.0; 3], false);
    assert_eq!(with.status, SolveStatus::Converged, "{with:?}");
    assert_eq!(without.status, SolveStatus::Converged, "{without:?}");
    let ipopt = 2185.970904921463;
    assert!(
        (with.objective - ipopt).abs() < 1e-7 * ipopt,
        "{}",
        with.objective
    );
    assert!((without.objective - ipopt).abs() < 1e-7 * ipopt);
    assert!(with.iterations <= 35, "{with:?}");
    assert!(without.iterations > 2 * with.iterations, "{without:?}");
}

#[test]
fn the_fallback_never_costs_iterations_on_shorter_horizons_or_the_pendulum() {
    for n in [10, 30, 100] {
        let ocp = seed_mpc(n);
        let (with, without) = (cold(&ocp, [0.0; 3], true), cold(&ocp, [0.0; 3], false));
        assert!(with.status.is_converged() && without.status.is_converged());
        assert!((with.objective - without.objective).abs() < 1e-8 * without.objective);
        assert!(
            with.iterations <= without.iterations,
            "N = {n}: {with:?} {without:?}"
        );
    }
    let ocp = cart_pendulum::swing_up();
    let (with, without) = (
        cold(&ocp, cart_pendulum::X0, true),
        cold(&ocp, cart_pendulum::X0, false),
    );
    assert!((with.objective - without.objective).abs() < 1e-9 * without.objective);
    assert!(
        with.iterations <= without.iterations,
        "{with:?} {without:?}"
    );
}
