//! Solves one seed MPC problem from the start state and prints the solver's report.
//!
//! `cargo run --release -p recede --example seed_mpc`

use recede::model::{Discretized, Integrator, Unicycle};
use recede::ocp::{Bounds, TrackingOcp};
use recede::solver::{Solver, SolverSettings};
use std::f64::consts::FRAC_PI_4;

fn main() {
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
    ocp.control_bounds = Bounds::new([-0.6, -FRAC_PI_4], [0.6, FRAC_PI_4]);
    let mut solver = Solver::<3, 2>::new(30, 0, SolverSettings::default()).expect("valid settings");
    solver.initialize_constant(&ocp, [0.0; 3], [0.0; 2]);
    let info = solver.solve(&ocp);
    println!("{info:?}");
    println!("u0 = {:?}", solver.iterate().control(0));
    println!("xN = {:?}", solver.iterate().state(30));
    // Warm start: shift and re-solve from the next state.
    let next = solver.iterate().state(1);
    solver.iterate_mut().shift(None);
    ocp.initial_state = next;
    let info = solver.solve(&ocp);
    println!("warm: {info:?}");
    let t = std::time::Instant::now();
    let reps: u32 = std::env::var("REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    for _ in 0..reps {
        solver.initialize_constant(&ocp, next, [0.0; 2]);
        solver.solve(&ocp);
    }
    println!("cold solve: {:?}", t.elapsed() / reps);
}
