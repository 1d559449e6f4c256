//! One interior-point iteration and its parts, next to their floating-point operation
//! counts: how far each is from the arithmetic it must do.
//!
//! `cargo bench -p recede --bench iteration`
//!
//! Each group is a warm closed-loop step of one problem (the iterate of a converged solve,
//! shifted, its first state the prediction), split as the real-time mode splits it:
//!
//! - `prepare`: every stage's derivatives, the residuals, the barrier condensing and the
//!   Riccati factorisation ([`Solver::prepare_realtime`]);
//! - `feedback`: the first control for the measured state, `u0 + K0 dx0 + k0`
//!   ([`Solver::feedback`]);
//! - `finish`: the Riccati rollout, the multiplier steps and the fraction-to-the-boundary
//!   step ([`Solver::finish_realtime`]);
//! - `derivatives`: every stage's step derivatives alone, one call per stage;
//! - `one iteration`: [`Solver::solve`] capped at one iteration from the same iterate
//!   (start, evaluation, step, line search and the evaluation at the new point).
//!
//! Criterion's throughput is in floating-point operations (it prints `elem/s`: read
//! flop/s). `prepare` and `finish` carry the Riccati recursion's own count
//! ([`riccati_flops`]: the backward factorisation for `prepare`, the rollout for `finish`),
//! so their rate says how much of each phase is the recursion's arithmetic; `derivatives`
//! carries the count of the model's step program ([`StepProgram::flops`]: the same
//! recording as generated code, so the same count for a generated step). Each group prints
//! its counts per stage once, before it runs.
//!
//! One run on 2026-12-24 (shared 2-core machine, load about 1, `-- --warm-up-time 1
//! --measurement-time 2`), criterion medians; the flop counts are the ones the groups print:
//!
//! | | seed MPC, N = 30 | pendulum, N = 20, generated step | pendulum, N = 20, equations |
//! |---|---|---|---|
//! | Riccati flops per stage, backward + forward | 323 + 60 | 429 + 80 | 429 + 80 |
//! | step derivative flops per stage (program count) | 68 | 2,547 | 2,450 |
//! | `prepare` | 8.11 µs | 12.6 µs | 32.2 µs |
//! | `feedback` | 0.23 µs | 0.23 µs | 0.20 µs |
//! | `finish` | 3.17 µs | 0.91 µs | 1.47 µs |
//! | `derivatives` (all stages) | 1.73 µs | 6.73 µs | 25.8 µs |
//! | `one iteration` | 24.3 µs | 22.7 µs | 68.9 µs |
//!
//! Where an iteration's time goes, from these rows:
//! - `prepare` less `derivatives` (the residuals, the condensing and the factorisation) is
//!   5.9-6.4 µs on every problem, for about 10,000 flops of Riccati recursion: 1.3-1.5
//!   Gflop/s if it were all recursion.
//! - `one iteration` holds two evaluations of the derivatives (at the start and at the
//!   accepted point): less one, the pendulum's iteration is about 16 µs, of which the
//!   factorisation is 6 µs, the step 1 µs, and the start, the line search and the
//!   residuals the other 9 µs.
//! - The generated step runs its 2,547 counted flops per stage in 336 ns; the same
//!   recording run as a program (the equations) takes 1.29 µs per stage, 3.8x.
//! - The seed's `finish` is 3.5x the pendulum's for a rollout of the same size: it also
//!   steps the multipliers of the state bounds and of the obstacles' elastic constraints.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use recede::model::codegen::StepProgram;
use recede::model::{Discretized, Integrator, StepModel, Unicycle};
use recede::ocp::Ocp;
use recede::scenario::build::mpc as build_mpc;
use recede::scenario::Scenario;
use recede::solver::{Solver, SolverSettings};
use std::hint::black_box;

/// The floating-point operations of the Riccati recursion of one Newton step over `n`
/// stages with `nx` states and `nu` controls, as `solver/riccati.rs` computes it (each
/// product, sum, division and square root counts one): `(backward, forward)`, the
/// factorisation and the rollout.
///
/// Per stage, backward: `PA`, `PB`, `e = p + Pc`, `R + B'PB`, `S + B'PA`, `Q + A'PA`, the
/// diagonal shifts, the Cholesky factor of the reduced control Hessian, the triangular
/// solves for `Y = L^-1 S`, `y`, the gain and the feedforward, the cost-to-go `Q - Y'Y`
/// (upper triangle) and `q + A'e - Y'y`. Forward: `du = K dx + k`, `lam = P dx + p` and
/// `dx+ = A dx + B du + c`.
fn riccati_flops(nx: usize, nu: usize, n: usize) -> (usize, usize) {
    // An r x k matrix times a k x c one.
    let product = |r: usize, k: usize, c: usize| r * c * (2 * k - 1);
    let (x, u) = (nx, nu);
    let backward = product(x, x, x)
        + product(x, x, u)
        + product(x, x, 1)
        + x
        + product(u, x, u)
        + u * u
        + product(u, x, x)
        + u * x
        + product(x, x, x)
        + x * x
        + u
        + x
        + u * (u + 1) * (2 * u + 1) / 6
        + x * u * u
        + product(u, x, 1)
        + u
        + u * u
        + u * x
        + x * u * u
        + u
        + u * u
        + x * (x + 1) / 2 * 2 * u
        + product(x, x, 1)
        + x
        + product(x, u, 1)
        + x;
    let forward =
        product(u, x, 1) + u + product(x, x, 1) + x + product(x, x, 1) + product(x, u, 1) + 2 * x;
    (n * backward, n * forward)
}

/// A warm closed-loop step of `problem`: the solver after a converged solve from `x0`, its
/// iterate shifted, and the problem whose first state is the shifted plan's.
fn warm_step<P, const NX: usize, const NU: usize>(
    mut problem: P,
    x0: [f64; NX],
    set_initial: impl Fn(&mut P, [f64; NX]),
) -> (Solver<NX, NU>, P)
where
    P: Ocp<NX, NU>,
{
    let n = problem.horizon();
    let mut solver = Solver::<NX, NU>::new(n, 0, SolverSettings::default()).expect("settings");
    set_initial(&mut problem, x0);
    solver.initialize_constant(&problem, x0, [0.0; NU]);
    let info = solver.solve(&problem);
    assert!(info.status.is_usable(), "{:?}", info.status);
    solver.iterate_mut().shift(None);
    set_initial(&mut problem, solver.iterate().state(0));
    (solver, problem)
}

/// The groups of one problem (see the file's documentation); `model` is its step, for the
/// derivative rows, and `program` the step program of the same model (whose flop count is
/// generated code's too: the same recording).
fn iteration<P, M, const NX: usize, const NU: usize>(
    c: &mut Criterion,
    name: &str,
    (solver, problem): (&Solver<NX, NU>, &P),
    model: &M,
    program: &StepProgram<NX, NU>,
) where
    P: Ocp<NX, NU> + Clone,
    M: StepModel<NX, NU>,
{
    let n = problem.horizon();
    let (back, fwd) = riccati_flops(NX, NU, n);
    let derivative_flops = program.flops(true);
    println!(
        "{name}: N = {n}; Riccati {} + {} flops per stage (backward + forward), {} + {} in all; \
         step derivatives {derivative_flops} flops per stage ({} operations)",
        back / n,
        fwd / n,
        back,
        fwd,
        program.operations(),
    );
    // The measured state: off the prediction, so the feedback and the rollout move.
    let mut x_meas = solver.iterate().state(0);
    x_meas[0] += 0.01;
    let points: Vec<([f64; NX], [f64; NU])> = (0..n)
        .map(|k| (solver.iterate().state(k), solver.iterate().control(k)))
        .collect();
    let weights = [0.5; NX];

    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(back as u64));
    group.bench_function("prepare", |b| {
        b.iter_batched(
            || solver.clone(),
            |mut s| black_box(s.prepare_realtime(problem)),
            BatchSize::SmallInput,
        )
    });
    let mut prepared = solver.clone();
    prepared.prepare_realtime(problem).expect("prepared");
    group.throughput(Throughput::Elements((2 * NU * NX) as u64));
    group.bench_function("feedback", |b| {
        b.iter_batched(
            || prepared.clone(),
            |mut s| black_box(s.feedback(x_meas)),
            BatchSize::SmallInput,
        )
    });
    let mut fed = prepared.clone();
    fed.feedback(x_meas).expect("feedback");
    group.throughput(Throughput::Elements(fwd as u64));
    group.bench_function("finish", |b| {
        b.iter_batched(
            || fed.clone(),
            |mut s| black_box(s.finish_realtime()),
            BatchSize::SmallInput,
        )
    });
    group.throughput(Throughput::Elements((n * derivative_flops) as u64));
    group.bench_function("derivatives", |b| {
        b.iter(|| {
            for (x, u) in &points {
                black_box(model.step_derivatives(x, u, &weights));
            }
        })
    });
    let mut capped = solver.clone();
    let one = SolverSettings {
        max_iterations: 1,
        ..SolverSettings::default()
    };
    capped.set_settings(one).expect("settings");
    group.throughput(Throughput::Elements((back + fwd) as u64));
    group.bench_function("one iteration", |b| {
        b.iter_batched(
            || capped.clone(),
            |mut s| black_box(s.solve(problem)),
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

fn seed(c: &mut Criterion) {
    let scenario = Scenario::builtin("seed").expect("seed");
    let model = Discretized::new(Unicycle, scenario.dt, scenario.integrator);
    let mpc = build_mpc(model, &scenario, SolverSettings::default()).expect("mpc");
    let (solver, problem) = warm_step(mpc.problem().clone(), [0.3, 0.2, 0.0], |p, x| {
        p.initial_state = x
    });
    let program = StepProgram::for_dynamics(&Unicycle, scenario.integrator).expect("no branch");
    iteration(
        c,
        "seed MPC (unicycle, hand-written)",
        (&solver, &problem),
        &problem.model,
        &program,
    );
}

fn pendulum(c: &mut Criterion) {
    let program = StepProgram::for_dynamics(&cart_pendulum::CartPendulum, Integrator::Rk4)
        .expect("no branch");
    let generated = cart_pendulum::swing_up_with(cart_pendulum::GeneratedCartPendulum);
    let (solver, problem) = warm_step(generated, cart_pendulum::X0, |p, x| p.initial_state = x);
    iteration(
        c,
        "pendulum swing-up (generated step)",
        (&solver, &problem),
        &problem.model,
        &program,
    );
    let equations = cart_pendulum::equations();
    let program = equations
        .step_program(Integrator::Rk4)
        .expect("the pendulum does not branch")
        .clone();
    let (solver, problem) = warm_step(
        cart_pendulum::swing_up_with(equations),
        cart_pendulum::X0,
        |p, x| p.initial_state = x,
    );
    iteration(
        c,
        "pendulum swing-up (equations, step program)",
        (&solver, &problem),
        &problem.model,
        &program,
    );
}

criterion_group!(benches, seed, pendulum);
criterion_main!(benches);
