//! The acados getting-started problem with recede: swing up the pendulum on a cart.
//!
//! ```sh
//! cargo run --release -p recede --example pendulum [-- --json] [--gauss-newton]
//! ```
//!
//! N = 20, Tf = 1 s, one RK4 step per interval, |F| <= 80, x0 = [0, pi, 0, 0], cost
//! `0.5 dt (x'Qx + u'Ru)` per stage plus `0.5 x_N'Q x_N`, Q = 2 diag(1e3, 1e3, 1e-2, 1e-2),
//! R = 2e-2 (the model in `support/cart_pendulum.rs`; its derivatives are automatic).
//!
//! - cold: every state x0, every control 0, solved repeatedly (median solve time);
//! - closed loop: 100 steps of 50 ms, each a warm-started solve from the simulated state
//!   (the same RK4 model), the first control applied.
//!
//! `--gauss-newton` drops the curvature of the dynamics from the Hessian (the choice of
//! acados' getting-started solver): cheaper iterations, more of them.
//!
//! `--json` prints `{"cold": {"objective", "iterations", "median_us"}, "closed_loop":
//! {"steps", "median_us", "max_us", "upright"}}`.

mod support {
    pub mod cart_pendulum;
}

use recede::ocp::Ocp;
use recede::solver::{HessianMode, Solver, SolverSettings};
use support::cart_pendulum::{swing_up, X0};

/// Closed-loop steps (5 s).
const STEPS: usize = 100;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn settings() -> SolverSettings {
    let gn = std::env::args().any(|a| a == "--gauss-newton");
    SolverSettings {
        tolerance: 1e-8,
        hessian: if gn {
            HessianMode::GaussNewton
        } else {
            HessianMode::Exact
        },
        ..SolverSettings::default()
    }
}

fn main() {
    let json = std::env::args().any(|a| a == "--json");
    let repeats: usize = std::env::var("REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(51);
    let mut ocp = swing_up();
    let mut solver = Solver::<4, 1>::new(ocp.horizon(), 0, settings()).expect("settings");

    // Cold solves.
    let mut cold_times = Vec::new();
    let mut cold = None;
    for _ in 0..repeats {
        solver.initialize_constant(&ocp, X0, [0.0]);
        let info = solver.solve(&ocp);
        cold_times.push(info.solve_time.as_secs_f64());
        cold = Some(info);
    }
    let cold = cold.expect("at least one solve");

    // Closed loop: warm starts from the shifted previous solution.
    let mut x = X0;
    let mut times = Vec::new();
    let mut failures = 0;
    solver.initialize_constant(&ocp, x, [0.0]);
    for step in 0..STEPS {
        ocp.initial_state = x;
        if step > 0 {
            solver.iterate_mut().shift(None);
        }
        let info = solver.solve(&ocp);
        if !info.status.is_usable() {
            failures += 1;
        }
        times.push(info.solve_time.as_secs_f64());
        let u = solver.iterate().control(0);
        x = ocp.model.step(&x, &u);
    }
    let theta = x[1].sin().atan2(x[1].cos());
    let upright = theta.abs() < 0.05 && x[3].abs() < 0.1 && x[0].abs() < 0.1 && failures == 0;
    let max = times.iter().copied().fold(0.0, f64::max);
    let med = median(times);
    let cold_med = median(cold_times);
    if json {
        println!(
            "{{\"cold\": {{\"objective\": {:.10}, \"iterations\": {}, \"median_us\": {:.1}}}, \"closed_loop\": {{\"steps\": {STEPS}, \"median_us\": {:.1}, \"max_us\": {:.1}, \"upright\": {upright}}}}}",
            cold.objective,
            cold.iterations,
            cold_med * 1e6,
            med * 1e6,
            max * 1e6
        );
    } else {
        println!(
            "cold: {:?}, objective {:.10}, {} iterations, median {:.1} us over {repeats} solves",
            cold.status,
            cold.objective,
            cold.iterations,
            cold_med * 1e6
        );
        println!(
            "closed loop: {STEPS} steps, median {:.1} us, max {:.1} us, final state {:?}, upright {upright}",
            med * 1e6,
            max * 1e6,
            x
        );
    }
}
