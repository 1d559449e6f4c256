//! The adaptive (Mehrotra probing) barrier against the monotone one: the same IPOPT optimum
//! of the cold seed MPC (N = 300, reference case `seed_mpc_n300`) and of the pendulum
//! swing-up, and the iteration counts of both strategies side by side.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/seed_mpc.rs"]
mod seed_mpc;

use recede::ocp::Ocp;
use recede::solver::{BarrierStrategy, SolveInfo, SolveStatus, Solver, SolverSettings};
use seed_mpc::seed_mpc;

fn cold<P: Ocp<NX, NU>, const NX: usize, const NU: usize>(
    ocp: &P,
    x: [f64; NX],
    barrier: BarrierStrategy,
) -> SolveInfo {
    let settings = SolverSettings {
        barrier,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<NX, NU>::new(ocp.horizon(), 0, settings).expect("settings");
    solver.initialize_constant(ocp, x, [0.0; NU]);
    solver.solve(ocp)
}

#[test]
fn the_adaptive_barrier_reaches_the_ipopt_optimum_of_the_cold_n300_seed_mpc() {
    let ocp = seed_mpc(300);
    let monotone = cold(&ocp, [0.0; 3], BarrierStrategy::Monotone);
    let adaptive = cold(&ocp, [0.0; 3], BarrierStrategy::Adaptive);
    eprintln!(
        "N = 300: monotone {} iterations, adaptive {}",
        monotone.iterations, adaptive.iterations
    );
    assert_eq!(monotone.status, SolveStatus::Converged, "{monotone:?}");
    assert_eq!(adaptive.status, SolveStatus::Converged, "{adaptive:?}");
    let ipopt = 2185.970904921463;
    for info in [&monotone, &adaptive] {
        assert!(
            (info.objective - ipopt).abs() < 1e-7 * ipopt,
            "{}",
            info.objective
        );
    }
}

#[test]
fn both_barriers_agree_on_shorter_horizons_and_the_pendulum() {
    for n in [10, 30, 100] {
        let ocp = seed_mpc(n);
        let monotone = cold(&ocp, [0.0; 3], BarrierStrategy::Monotone);
        let adaptive = cold(&ocp, [0.0; 3], BarrierStrategy::Adaptive);
        eprintln!(
            "N = {n}: monotone {} iterations, adaptive {}",
            monotone.iterations, adaptive.iterations
        );
        assert!(monotone.status.is_converged() && adaptive.status.is_converged());
        assert!((monotone.objective - adaptive.objective).abs() < 1e-8 * monotone.objective);
    }
    let ocp = cart_pendulum::swing_up();
    let monotone = cold(&ocp, cart_pendulum::X0, BarrierStrategy::Monotone);
    let adaptive = cold(&ocp, cart_pendulum::X0, BarrierStrategy::Adaptive);
    eprintln!(
        "pendulum: monotone {} iterations, adaptive {}",
        monotone.iterations, adaptive.iterations
    );
    assert!(monotone.status.is_converged() && adaptive.status.is_converged());
    assert!((monotone.objective - adaptive.objective).abs() < 1e-9 * monotone.objective);
}

/// A warm solve after the first state moved (the closed loop's situation), with the given
/// warm barrier rule: its objective and the iteration count.
fn warm_after_a_move(warm_barrier: BarrierStrategy) -> (SolveInfo, f64) {
    let mut ocp = seed_mpc(30);
    let settings = SolverSettings {
        warm_barrier,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<3, 2>::new(ocp.horizon(), 0, settings).expect("settings");
    solver.initialize_constant(&ocp, [0.0; 3], [0.0; 2]);
    assert_eq!(solver.solve(&ocp).status, SolveStatus::Converged);
    ocp.initial_state = [0.05, -0.03, 0.1];
    let warm = solver.solve(&ocp);
    let reference = cold(&ocp, [0.0; 3], BarrierStrategy::Monotone);
    assert_eq!(reference.status, SolveStatus::Converged);
    (warm, reference.objective)
}

#[test]
fn warm_solves_reach_the_cold_optimum_with_either_warm_barrier() {
    for strategy in [BarrierStrategy::Monotone, BarrierStrategy::Adaptive] {
        let (warm, cold_objective) = warm_after_a_move(strategy);
        assert_eq!(
            warm.status,
            SolveStatus::Converged,
            "{strategy:?}: {warm:?}"
        );
        assert!(
            (warm.objective - cold_objective).abs() < 1e-8 * cold_objective,
            "{strategy:?}: warm {} against cold {cold_objective}",
            warm.objective
        );
        println!("{strategy:?}: warm solve in {} iterations", warm.iterations);
    }
}
