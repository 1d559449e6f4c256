//! The exact derivatives of one discrete step (value, Jacobians, multiplier-weighted
//! Hessian), per stage, for a user model with no hand-written derivatives.
//!
//! `cargo bench -p recede --bench derivatives`
//!
//! - `whole-step AD`: three passes of second-order / hyper-dual numbers through the whole
//!   discrete step (x directions, u directions, mixed pairs): what the solver falls back to
//!   when a step has no derivatives of its own;
//! - `recorded per point`: the right-hand side recorded on an operation tape at each stage
//!   point, swept, and propagated through the stages in `f64` (the earlier RK4 path, kept
//!   as the tests' reference);
//! - `step tape`: [`Discretized::step_derivatives`] without hand-written derivatives, either
//!   rule: the whole step recorded on the compact tape at the point and swept once forward
//!   (tangents over all inputs) and once in reverse (first-order adjoints), the weighted
//!   Hessian summed over the nodes with second partials; `no weights`: the same call with
//!   all weights zero (a Gauss-Newton iteration: the forward sweep only);
//! - `hand-written`: the unicycle's own derivatives (through the RK4 propagation for RK4);
//! - `generated`: the right-hand side's derivatives as straight-line code written by
//!   `recede::model::codegen` (`support/cart_pendulum_derivatives.rs`,
//!   `tests/common/unicycle_derivatives.rs`), through the same propagation as hand-written
//!   ones;
//! - `generated step`: the whole discrete step's derivatives as straight-line code
//!   (`support/cart_pendulum_step.rs`, RK4 over the pendulum's sample time);
//! - `step program`: the same recording kept as data (`recede::model::codegen::StepProgram`)
//!   and run at every point; in the group `cart pendulum as equations`, the pendulum written
//!   as equations, whose derivatives come from its programs, against the same equations on
//!   the step tape (what equation models used before). One run on 2026-12-22, load 2:
//!   equations RK4 4.39 µs on the tape, 2.62 µs as a program; the Rust pendulum's RK4 step
//!   2.4-2.6 µs on the tape and 2.4-3.0 µs as a program (three runs), its Euler step 690-698
//!   ns and 496-510 ns; the unicycle's RK4 step 1.03-1.09 µs and 657-687 ns.
//!
//! 2026-12-21, the Hessian summed over the curved nodes instead of a forward-over-reverse
//! sweep, no Hessian work without weights, the operand order checked at each push: one
//! session on the shared machine at load 3-5 (other sessions building), the builds before
//! and after alternated, two runs each (medians of each run; `-- --warm-up-time 1
//! --measurement-time 2 "step tape|hand-written|whole-step"`), and the instructions per
//! call of the step tape under callgrind (`valgrind --tool=callgrind <bench binary> --bench
//! --profile-time 1 "<case>"`, inclusive instructions of the tape's `derivatives` over its
//! calls; callgrind counts the `memset` of the earlier sweep's clearing once per byte, so
//! the before column overstates it by about 5,000 on the pendulum's RK4 step):
//!
//! | per stage | whole-step AD | step tape before | step tape after | hand-written | instructions before / after |
//! |---|---|---|---|---|---|
//! | cart pendulum, RK4 | 6.2-9.6 µs | 2.98, 3.07 µs | 3.63, 2.95 µs | - | 23,162 / 17,886 |
//! | cart pendulum, RK4, no weights | - | - | 1.66, 1.58 µs | - | - / 9,564 |
//! | cart pendulum, Euler | 1.5-2.4 µs | 935, 750 ns | 734, 688 ns | - | 4,777 / 4,622 |
//! | unicycle, RK4 | 1.5-2.6 µs | 1.67, 1.24 µs | 1.28, 1.38 µs | 0.76-0.94 µs | 8,355 / 7,059 |
//! | unicycle, Euler | 0.31-0.41 µs | 406, 440 ns | 373, 353 ns | 68-88 ns | 2,389 / 2,075 |
//!
//! The times are 2-3x the quiet-machine ones below and too noisy to rank the builds with the
//! Hessian: the exact step costs what it did (the curvature sum, about 6,000 of the
//! pendulum's 17,900 instructions, is a rank-two update of the Hessian's lower triangle per
//! curved node, which on SSE2 costs about what the forward-over-reverse sweep's two rows per
//! node did; it saves the sums' and differences' rows and the per-call clearing). Without
//! weights the step is about half the exact one. The unicycle's RK4 step stays 1.5-1.8x the
//! hand-written one in these runs.
//!
//! Criterion medians on the shared 2-core machine (2026-12-15, load 1-2, other builds
//! running; `-- --warm-up-time 1 --measurement-time 2`, the build before and after this
//! file's last change alternated, two runs each; the two middle columns from a run of an
//! earlier build with both paths, half an hour before, at load 0.4):
//!
//! | per stage | whole-step AD | recorded per point | replayed program (removed) | step tape | hand-written |
//! |---|---|---|---|---|---|
//! | cart pendulum, RK4 | 2.72-2.89 µs | 1.49 µs | 1.37 µs | 1.05-1.12 µs | - |
//! | cart pendulum, Euler | 632-665 ns | - | - | 287-304 ns | - |
//! | unicycle, RK4 | 537-539 ns | 721 ns | 881 ns | 473-476 ns | 302-318 ns |
//! | unicycle, Euler | 121-125 ns | 160 ns | - | 162-166 ns | 33-46 ns |
//!
//! Against the targets: the pendulum's RK4 stage is 2.4-2.7x faster than whole-step dual
//! numbers (target 8x), the unicycle's 1.5-1.6x slower than hand-written (target 1.5x). In
//! a run of the final build at load 3: pendulum RK4 9.8 µs with dual numbers, 3.4 µs on the
//! tape (2.9x); unicycle RK4 1.40 µs against 0.91 µs hand-written (1.53x). On the 4-operation unicycle the Euler
//! step is 1.35x slower than dual numbers (the fixed cost of a recording dominates), on the
//! pendulum 2.2x faster, so the Euler rule uses the tape too.
//!
//! Where the time went before 2026-12-21 (perf, the pendulum's step tape): the two sweeps 57 %, the model's
//! evaluation with the recording number 11 % and the thread-local pushes 7 %, `sin_cos`
//! 9 % (four per step, as in a plain evaluation), the setup and the copy into the result
//! 8 %, zeroing the adjoints 3 %. The sweeps are bound by arithmetic: every node pays
//! `phi_a`, `phi_b` and three second partials over `NX + NU` lanes (padded to pairs).
//!
//! Measured alternatives, not kept:
//! - stage tapes (2026-12-21, acados-ERK style): the right-hand side recorded on the compact
//!   tape once per stage point, each recording swept over its *live* inputs only (those an
//!   operation reads: 3 of 5 on the pendulum, 2 of 5 on the unicycle; not padded to pairs),
//!   the stages chained in
//!   `f64` (`S_{i+1} = [I 0] + a_i dt J_i S_i`, adjoints back through the stages, the
//!   Hessian as `sum_i S_i' (mu_i' f'') S_i`). Exact (the property tests passed), but not
//!   faster: in one run at load 3 (medians, same binary) pendulum RK4 3.17 µs against 3.21 µs
//!   for the step tape and 11.2 µs for dual numbers, pendulum Euler 847 ns against 780 ns,
//!   unicycle RK4 1.18 µs against 845 ns (hand-written 528 ns), unicycle Euler 322 ns against
//!   268 ns; two more runs (load 2) gave pendulum RK4 2.60 and 3.09 µs against 3.02 and
//!   2.21 µs, unicycle RK4 1.29 µs against 1.10 µs, the Euler steps 5-10 % faster: no
//!   consistent gain. perf on the pendulum (shares of the samples): the two sweeps 33 %, the lane
//!   analysis, the per-stage Jacobian and Hessian products and the driver (recording setup,
//!   chaining, copies) 35 %, the model's evaluation and `sin_cos` 17 %: the fewer lanes and
//!   the stages' linear combinations without nodes save what four recordings and the
//!   chaining in `f64` cost again (the code is in the history, commit "experiment: stage
//!   tapes");
//! - the replayed program (the right-hand side recorded once per model and thread,
//!   replayed at each stage point, checked against a plain evaluation, propagated through
//!   the stages): above;
//! - a first step tape with an enum of operation kinds and a `match` per node in each
//!   sweep, with dead nodes removed before the sweeps: 3.9 µs on the pendulum, slower than
//!   the replay: perf put the time on the indirect jump after each node's dispatch (a
//!   mispredicted branch per node costs more than the multiplications by zero it saves);
//! - in the uniform sweeps, a branch that skips the second-order terms of sums and
//!   differences (about half the nodes of an RK4 step): no faster on the pendulum (within
//!   4 %, either way), 7 % slower on the unicycle;
//! - one joint pass of `Dual2SVec64<NX + NU>` per stage point (1.5x slower than whole-step
//!   AD on the pendulum), a dense second-order jet type (no faster than the tape).

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "../tests/common/generated_unicycle.rs"]
mod generated_unicycle;

use criterion::{criterion_group, criterion_main, Criterion};
use generated_unicycle::GeneratedUnicycle;
use nalgebra::{Const, SMatrix};
use num_dual::{Dual2SVec64, HyperDualSVec64};
use recede::model::codegen::StepProgram;
use recede::model::{Discretized, Dynamics, Integrator, Scalar, StepDerivatives, Unicycle};
use std::hint::black_box;

/// The unicycle without its hand-written derivatives: what a user model looks like.
#[derive(Clone, Copy)]
struct PlainUnicycle;

impl Dynamics<3, 2> for PlainUnicycle {
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        Unicycle.rhs(x, u)
    }
}

/// The earlier derivative path: three dual passes through the whole step.
fn whole_step_ad<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
    d: &Discretized<M>,
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> StepDerivatives<NX, NU> {
    type Hd<const P: usize, const Q: usize> = HyperDualSVec64<P, Q>;
    type D2<const N: usize> = Dual2SVec64<N>;
    let xd: [D2<NX>; NX] = std::array::from_fn(|i| D2::<NX>::from_re(x[i]).derivative(i));
    let uc: [D2<NX>; NU] = std::array::from_fn(|i| D2::<NX>::from_re(u[i]));
    let fxx = d.step(&xd, &uc);
    let ud: [D2<NU>; NU] = std::array::from_fn(|i| D2::<NU>::from_re(u[i]).derivative(i));
    let xc: [D2<NU>; NX] = std::array::from_fn(|i| D2::<NU>::from_re(x[i]));
    let fuu = d.step(&xc, &ud);
    let xm: [Hd<NX, NU>; NX] = std::array::from_fn(|i| Hd::<NX, NU>::from_re(x[i]).derivative1(i));
    let um: [Hd<NX, NU>; NU] = std::array::from_fn(|i| Hd::<NX, NU>::from_re(u[i]).derivative2(i));
    let fxu = d.step(&xm, &um);
    let mut lxx = D2::<NX>::from_re(0.0);
    let mut luu = D2::<NU>::from_re(0.0);
    let mut lxu = Hd::<NX, NU>::from_re(0.0);
    let mut out = StepDerivatives::<NX, NU> {
        f: nalgebra::SVector::zeros(),
        a: SMatrix::zeros(),
        b: SMatrix::zeros(),
        hxx: SMatrix::zeros(),
        hux: SMatrix::zeros(),
        huu: SMatrix::zeros(),
    };
    for i in 0..NX {
        out.f[i] = fxx[i].re;
        let rx: SMatrix<f64, 1, NX> = fxx[i].v1.unwrap_generic(Const::<1>, Const::<NX>);
        let ru: SMatrix<f64, 1, NU> = fuu[i].v1.unwrap_generic(Const::<1>, Const::<NU>);
        out.a.set_row(i, &rx);
        out.b.set_row(i, &ru);
        lxx += fxx[i] * w[i];
        luu += fuu[i] * w[i];
        lxu += fxu[i] * w[i];
    }
    out.hxx = lxx.v2.unwrap_generic(Const::<NX>, Const::<NX>);
    out.huu = luu.v2.unwrap_generic(Const::<NU>, Const::<NU>);
    let hxu: SMatrix<f64, NX, NU> = lxu.eps1eps2.unwrap_generic(Const::<NX>, Const::<NU>);
    out.hux = hxu.transpose();
    out
}

fn derivatives(c: &mut Criterion) {
    let (x, u, w) = ([0.1, 2.9, 0.3, -0.4], [12.0], [1.5, -2.0, 0.7, 0.3]);
    let d = Discretized::new(
        cart_pendulum::CartPendulum,
        cart_pendulum::DT,
        Integrator::Rk4,
    );
    let mut group = c.benchmark_group("cart pendulum, RK4");
    group.bench_function("whole-step AD", |b| {
        b.iter(|| whole_step_ad(black_box(&d), black_box(&x), black_box(&u), black_box(&w)))
    });
    group.bench_function("recorded per point", |b| {
        b.iter(|| d.step_derivatives_recorded(black_box(&x), black_box(&u), black_box(&w)))
    });
    group.bench_function("step tape", |b| {
        b.iter(|| d.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
    });
    // A Gauss-Newton iteration's call: the Hessian is not needed.
    group.bench_function("step tape, no weights", |b| {
        b.iter(|| d.step_derivatives(black_box(&x), black_box(&u), black_box(&[0.0; 4])))
    });
    let generated = Discretized::new(
        cart_pendulum::GeneratedRhsCartPendulum,
        cart_pendulum::DT,
        Integrator::Rk4,
    );
    group.bench_function("generated", |b| {
        b.iter(|| generated.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
    });
    let whole = Discretized::new(
        cart_pendulum::GeneratedCartPendulum,
        cart_pendulum::DT,
        Integrator::Rk4,
    );
    group.bench_function("generated step", |b| {
        b.iter(|| whole.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
    });
    group.bench_function("generated step, no weights", |b| {
        b.iter(|| whole.step_derivatives(black_box(&x), black_box(&u), black_box(&[0.0; 4])))
    });
    let program = StepProgram::for_dynamics(&cart_pendulum::CartPendulum, Integrator::Rk4)
        .expect("no branch");
    let dt = cart_pendulum::DT;
    group.bench_function("step program", |b| {
        b.iter(|| program.derivatives(dt, black_box(&x), black_box(&u), black_box(&w)))
    });
    group.bench_function("step program, no weights", |b| {
        b.iter(|| program.derivatives(dt, black_box(&x), black_box(&u), black_box(&[0.0; 4])))
    });
    group.finish();

    let d = Discretized::new(
        cart_pendulum::CartPendulum,
        cart_pendulum::DT,
        Integrator::Euler,
    );
    let mut group = c.benchmark_group("cart pendulum, Euler");
    group.bench_function("whole-step AD", |b| {
        b.iter(|| whole_step_ad(black_box(&d), black_box(&x), black_box(&u), black_box(&w)))
    });
    group.bench_function("step tape", |b| {
        b.iter(|| d.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
    });
    let generated = Discretized::new(
        cart_pendulum::GeneratedRhsCartPendulum,
        cart_pendulum::DT,
        Integrator::Euler,
    );
    group.bench_function("generated", |b| {
        b.iter(|| generated.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
    });
    let program = StepProgram::for_dynamics(&cart_pendulum::CartPendulum, Integrator::Euler)
        .expect("no branch");
    group.bench_function("step program", |b| {
        b.iter(|| program.derivatives(dt, black_box(&x), black_box(&u), black_box(&w)))
    });
    group.finish();

    let equations = cart_pendulum::equations();
    let taped = Discretized::new(
        cart_pendulum::EquationsOnTape(equations.clone()),
        cart_pendulum::DT,
        Integrator::Rk4,
    );
    let programmed = Discretized::new(equations, cart_pendulum::DT, Integrator::Rk4);
    let mut group = c.benchmark_group("cart pendulum as equations, RK4");
    group.bench_function("step tape", |b| {
        b.iter(|| taped.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
    });
    group.bench_function("step program", |b| {
        b.iter(|| programmed.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
    });
    group.bench_function("step program, no weights", |b| {
        b.iter(|| programmed.step_derivatives(black_box(&x), black_box(&u), black_box(&[0.0; 4])))
    });
    group.finish();

    let (x, u, w) = ([0.3, -0.2, 0.4], [0.5, 0.2], [1.5, -2.0, 0.7]);
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let plain = Discretized::new(PlainUnicycle, 0.1, integrator);
        let own = Discretized::new(Unicycle, 0.1, integrator);
        let generated = Discretized::new(GeneratedUnicycle, 0.1, integrator);
        let mut group = c.benchmark_group(format!("unicycle, {integrator:?}"));
        group.bench_function("whole-step AD", |b| {
            b.iter(|| {
                whole_step_ad(
                    black_box(&plain),
                    black_box(&x),
                    black_box(&u),
                    black_box(&w),
                )
            })
        });
        group.bench_function("recorded per point", |b| {
            b.iter(|| plain.step_derivatives_recorded(black_box(&x), black_box(&u), black_box(&w)))
        });
        group.bench_function("step tape", |b| {
            b.iter(|| plain.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
        });
        group.bench_function("hand-written", |b| {
            b.iter(|| own.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
        });
        group.bench_function("generated", |b| {
            b.iter(|| generated.step_derivatives(black_box(&x), black_box(&u), black_box(&w)))
        });
        let program = StepProgram::for_dynamics(&PlainUnicycle, integrator).expect("no branch");
        group.bench_function("step program", |b| {
            b.iter(|| program.derivatives(0.1, black_box(&x), black_box(&u), black_box(&w)))
        });
        group.finish();
    }
}

criterion_group!(benches, derivatives);
criterion_main!(benches);
