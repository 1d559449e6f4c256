//! The exact derivatives of one discrete step (value, Jacobians, multiplier-weighted
//! Hessian), per stage, for a user model with no hand-written derivatives.
//!
//! `cargo bench -p recede --bench derivatives`
//!
//! - `whole-step AD`: three passes of second-order / hyper-dual numbers through the whole
//!   discrete step (x directions, u directions, mixed pairs): the solver's path for the
//!   Euler rule;
//! - `recorded per point`: the right-hand side recorded on an operation tape at each stage
//!   point, swept, and propagated through the stages in `f64` (the RK4 path before the
//!   replay, and the fallback);
//! - `replayed program`: [`Discretized::step_derivatives`] for RK4, the right-hand side
//!   recorded once per model and replayed at each stage point (values and local partials,
//!   tangents over the active inputs only, forward over reverse for the Hessian), each
//!   replay checked against a plain evaluation of the model;
//! - `hand-written`: the unicycle's own derivatives (through the same propagation for RK4).
//!
//! One run on the shared 2-core machine under a load of about 7 (2026-12-15, criterion
//! medians, `-- --warm-up-time 1 --measurement-time 3`):
//!
//! | per stage | whole-step AD | recorded per point | replayed program | hand-written |
//! |---|---|---|---|---|
//! | cart pendulum, RK4 | 9.55 µs | 4.49 µs | 4.64 µs | - |
//! | unicycle, RK4 | 1.72 µs | 2.27 µs | 2.15 µs | 0.95 µs |
//! | unicycle, Euler | 340 ns | 484 ns | 577 ns | 99 ns |
//!
//! The replay is no faster than recording at every point: recording was not the cost.
//! A profile of the replayed pendulum (perf) puts the time in the reverse sweep (about
//! 20 %), the tangent sweep (13 %), `sin_cos` (10 %), the value and partials pass (8 %) and
//! the RK4 propagation's small matrix products (11 %); on the unicycle, with four operations
//! per point, the fixed cost per point (the propagation, the check, the copies) dominates.
//! The targets (pendulum 8x faster than whole-step AD, unicycle within 1.5x of
//! hand-written) need the interpretation itself gone: generated straight-line code per
//! model, or sweeps fused with the propagation.
//!
//! Measured alternatives, not kept: one joint pass of `Dual2SVec64<NX + NU>` per stage
//! point (1.5x slower than whole-step AD on the pendulum), a dense second-order jet type
//! (no faster than the tape), the tape (recorded or replayed) for the Euler rule (slower
//! than whole-step AD on the unicycle, table above).

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Const, SMatrix};
use num_dual::{Dual2SVec64, HyperDualSVec64};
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
    group.finish();

    let (x, u, w) = ([0.3, -0.2, 0.4], [0.5, 0.2], [1.5, -2.0, 0.7]);
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let plain = Discretized::new(PlainUnicycle, 0.1, integrator);
        let own = Discretized::new(Unicycle, 0.1, integrator);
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
        group.finish();
    }
}

criterion_group!(benches, derivatives);
criterion_main!(benches);
