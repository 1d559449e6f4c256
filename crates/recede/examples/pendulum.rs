//! The acados getting-started problem with recede: swing up the pendulum on a cart.
//!
//! ```sh
//! cargo run --release -p recede --example pendulum [-- --json] [--gauss-newton] [--rti] [--generated | --generated-rhs | --equations | --equations-tape]
//! ```
//!
//! N = 20, Tf = 1 s, one RK4 step per interval, |F| <= 80, x0 = [0, pi, 0, 0], cost
//! `0.5 dt (x'Qx + u'Ru)` per stage plus `0.5 x_N'Q x_N`, Q = 2 diag(1e3, 1e3, 1e-2, 1e-2),
//! R = 2e-2 (the model in `support/cart_pendulum.rs`; its derivatives are automatic, on the
//! operation tape, or with `--generated` the code `recede::model::codegen` generated from
//! it: the whole RK4 step's derivatives; with `--generated-rhs` the right-hand side's,
//! chained through the stages). `--equations` writes the model as equations, as a scenario
//! file does, whose derivatives come from the step program it records once
//! (`recede::model::codegen::StepProgram`); `--equations-tape` leaves the same equations'
//! derivatives to the tape, which records them at every point.
//!
//! - cold: every state x0, every control 0, solved repeatedly (median solve time);
//! - closed loop: 100 steps of 50 ms, each a warm-started solve from the simulated state
//!   (the same RK4 model), the first control applied.
//!
//! `--gauss-newton` drops the curvature of the dynamics from the Hessian (the choice of
//! acados' getting-started solver): cheaper iterations, more of them.
//!
//! `--rti` adds the same closed loop in real-time mode (one Newton step per sample, from a
//! converged solve at x0): each step prepared on the shifted iterate with its shifted first
//! state as the prediction, the control from the measured state, the step finished after
//! the control is "sent"; the loop is run `RTI_REPEATS` (default 10) times for the timing
//! medians. Its fixed barrier parameter is `realtime_mu`, set with `--mu <value>`
//! (default 1e-2).
//!
//! `--json` prints `{"cold": {"objective", "iterations", "median_us"}, "closed_loop":
//! {"steps", "median_us", "max_us", "upright", "cost"}}`, with `--rti` also `"rti": {"steps",
//! "prepare_median_us", "feedback_median_us", "finish_median_us", "upright", "cost",
//! "failures"}`; `cost` is the closed loop's cost, the sum of the stage costs of the
//! simulated states and applied controls.

mod support {
    pub mod cart_pendulum;
}

use recede::model::{Discretized, Dynamics};
use recede::ocp::{Ocp, TrackingOcp};
use recede::solver::{HessianMode, Solver, SolverSettings};
use std::time::Instant;
use support::cart_pendulum::{
    equations, swing_up, swing_up_with, EquationsOnTape, GeneratedCartPendulum,
    GeneratedRhsCartPendulum, X0,
};

/// The swing-up problem with the pendulum's derivatives on the tape or generated.
type SwingUp<M> = TrackingOcp<Discretized<M>, 4, 1>;

/// Closed-loop steps (5 s).
const STEPS: usize = 100;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn settings() -> SolverSettings {
    let gn = std::env::args().any(|a| a == "--gauss-newton");
    let args: Vec<String> = std::env::args().collect();
    let mu = args
        .iter()
        .position(|a| a == "--mu")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(SolverSettings::default().realtime_mu);
    SolverSettings {
        tolerance: 1e-8,
        realtime_mu: mu,
        hessian: if gn {
            HessianMode::GaussNewton
        } else {
            HessianMode::Exact
        },
        ..SolverSettings::default()
    }
}

fn main() {
    if std::env::args().any(|a| a == "--generated") {
        run(swing_up_with(GeneratedCartPendulum));
    } else if std::env::args().any(|a| a == "--generated-rhs") {
        run(swing_up_with(GeneratedRhsCartPendulum));
    } else if std::env::args().any(|a| a == "--equations") {
        run(swing_up_with(equations()));
    } else if std::env::args().any(|a| a == "--equations-tape") {
        run(swing_up_with(EquationsOnTape(equations())));
    } else {
        run(swing_up());
    }
}

fn run<M: Dynamics<4, 1> + Clone>(problem: SwingUp<M>) {
    let json = std::env::args().any(|a| a == "--json");
    let repeats: usize = std::env::var("REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(51);
    let mut ocp = problem.clone();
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
    let mut cost = 0.0;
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
        cost += ocp.stage_cost(0, &x, &u);
        x = ocp.model.step(&x, &u);
    }
    let upright = upright(&x) && failures == 0;
    let max = times.iter().copied().fold(0.0, f64::max);
    let med = median(times);
    let cold_med = median(cold_times);
    let rti = std::env::args()
        .any(|a| a == "--rti")
        .then(|| real_time(&mut solver, &problem));
    if json {
        let rti_json = rti.as_ref().map_or(String::new(), |r| {
            format!(
                ", \"rti\": {{\"steps\": {STEPS}, \"prepare_median_us\": {:.2}, \"feedback_median_us\": {:.3}, \"finish_median_us\": {:.2}, \"upright\": {}, \"cost\": {:.6}, \"failures\": {}}}",
                r.prepare * 1e6,
                r.feedback * 1e6,
                r.finish * 1e6,
                r.upright,
                r.cost,
                r.failures
            )
        });
        println!(
            "{{\"cold\": {{\"objective\": {:.10}, \"iterations\": {}, \"median_us\": {:.1}}}, \"closed_loop\": {{\"steps\": {STEPS}, \"median_us\": {:.1}, \"max_us\": {:.1}, \"upright\": {upright}, \"cost\": {cost:.6}}}{rti_json}}}",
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
            "closed loop: {STEPS} steps, median {:.1} us, max {:.1} us, final state {:?}, upright {upright}, cost {cost:.6}",
            med * 1e6,
            max * 1e6,
            x
        );
        if let Some(r) = rti {
            println!(
                "real-time iteration: {STEPS} steps, median prepare {:.2} us, feedback {:.3} us, finish {:.2} us, upright {}, cost {:.6}, failures {}",
                r.prepare * 1e6,
                r.feedback * 1e6,
                r.finish * 1e6,
                r.upright,
                r.cost,
                r.failures
            );
        }
    }
}

/// Whether the pendulum ends upright and still at the origin.
fn upright(x: &[f64; 4]) -> bool {
    let theta = x[1].sin().atan2(x[1].cos());
    theta.abs() < 0.05 && x[3].abs() < 0.1 && x[0].abs() < 0.1
}

/// Medians (seconds) and outcome of the real-time closed loop.
struct RealTime {
    prepare: f64,
    feedback: f64,
    finish: f64,
    upright: bool,
    cost: f64,
    failures: usize,
}

/// The closed loop in real-time mode, from a converged solve at x0, run `RTI_REPEATS`
/// times (identical runs) for the timing medians.
fn real_time<M: Dynamics<4, 1> + Clone>(
    solver: &mut Solver<4, 1>,
    problem: &SwingUp<M>,
) -> RealTime {
    let repeats: usize = std::env::var("RTI_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let (mut prepare, mut feedback, mut finish) = (Vec::new(), Vec::new(), Vec::new());
    let mut out = RealTime {
        prepare: 0.0,
        feedback: 0.0,
        finish: 0.0,
        upright: false,
        cost: 0.0,
        failures: 0,
    };
    for _ in 0..repeats.max(1) {
        let mut ocp = problem.clone();
        solver.initialize_constant(&ocp, X0, [0.0]);
        let converged = solver.solve(&ocp).status.is_usable();
        let mut x = X0;
        let mut cost = 0.0;
        let mut failures = usize::from(!converged);
        for step in 0..STEPS {
            if step > 0 {
                solver.iterate_mut().shift(None);
                // The shifted plan's first state is the prediction of the measured one.
                ocp.initial_state = solver.iterate().state(0);
            }
            let t0 = Instant::now();
            let prepared = solver.prepare_realtime(&ocp);
            let t1 = Instant::now();
            let sent = prepared.and_then(|()| solver.feedback(x));
            let t2 = Instant::now();
            // The fallback: the shifted previous plan's first control.
            let u = sent.unwrap_or_else(|_| solver.iterate().control(0));
            let finished = solver.finish_realtime();
            let t3 = Instant::now();
            failures += usize::from(finished.is_err());
            prepare.push((t1 - t0).as_secs_f64());
            feedback.push((t2 - t1).as_secs_f64());
            finish.push((t3 - t2).as_secs_f64());
            cost += ocp.stage_cost(0, &x, &u);
            x = ocp.model.step(&x, &u);
        }
        out.upright = upright(&x) && failures == 0;
        out.cost = cost;
        out.failures = failures;
    }
    out.prepare = median(prepare);
    out.feedback = median(feedback);
    out.finish = median(finish);
    out
}
