//! No heap allocation inside a solve once the solver exists: a counting global allocator
//! (this test binary's own) sees none during cold solves, nor during warm solves of the
//! shifted solution, of the seed MPC (Euler, hand-written derivatives) and of the pendulum
//! swing-up (RK4 on the operation tape, whose thread-local buffers are sized by the first
//! solve). Only the test's own thread is counted: the test harness's main thread allocates
//! while a test runs (its timeout queue), and on a loaded machine that used to land inside
//! the measured solves.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::allocations;
use recede::model::{Discretized, Integrator, Unicycle};
use recede::ocp::{Bounds, Ocp, TrackingOcp};
use recede::solver::{Solver, SolverSettings};

fn check<P: Ocp<NX, NU>, const NX: usize, const NU: usize>(ocp: &P, x: [f64; NX]) {
    let mut solver =
        Solver::<NX, NU>::new(ocp.horizon(), 0, SolverSettings::default()).expect("settings");
    // The first solve sizes the thread-local tape.
    solver.initialize_constant(ocp, x, [0.0; NU]);
    assert!(solver.solve(ocp).status.is_converged());
    let cold = allocations(|| {
        solver.initialize_constant(ocp, x, [0.0; NU]);
        let info = solver.solve(ocp);
        assert!(info.status.is_converged());
    });
    assert_eq!(cold, 0, "allocations in a cold solve");
    // Warm solves, as in a closed loop: the solution shifted by one stage, solved again.
    for step in 0..5 {
        let warm = allocations(|| {
            solver.iterate_mut().shift(None);
            let info = solver.solve(ocp);
            assert!(info.status.is_usable(), "warm solve {step}: {info:?}");
        });
        assert_eq!(warm, 0, "allocations in warm solve {step}");
    }
}

#[test]
fn solves_do_not_allocate() {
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
    check(&ocp, [0.0; 3]);
    check(&cart_pendulum::swing_up(), cart_pendulum::X0);
}

#[test]
fn the_counting_allocator_sees_an_allocation() {
    // Without this the zero counts above would pass with an allocator that counts nothing.
    let count = allocations(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert!(count >= 1, "{count}");
}
