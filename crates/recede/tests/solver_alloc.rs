//! No heap allocation inside a solve once the solver exists: a counting global allocator
//! (this test binary's own) sees none during cold solves, nor during warm solves of the
//! shifted solution, of the seed MPC (Euler, hand-written derivatives) and of the pendulum
//! swing-up (RK4 on the operation tape, whose thread-local buffers are sized by the first
//! solve).

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;

use recede::model::{Discretized, Integrator, Unicycle};
use recede::ocp::{Bounds, Ocp, TrackingOcp};
use recede::solver::{Solver, SolverSettings};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread's allocations count: only the measuring thread's, not the test
    /// harness's own bookkeeping on the main thread, which runs at the same time.
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

/// Counts an allocation made on a thread inside [`allocations`].
fn count() {
    if COUNTED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f`.
fn allocations(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTED.with(|c| c.set(true));
    f();
    COUNTED.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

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
