//! Solve times of the seed problems: one MPC and one MHE solve, cold and warm, the MPC
//! against its horizon, and the whole seed closed loop.
//!
//! `cargo bench -p recede --bench solve` (criterion reports medians and spreads; the
//! side-by-side comparison with CasADi is `cargo run --release -p recede --example compare`).

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use recede::estimator::Estimator;
use recede::model::{Discretized, Unicycle};
use recede::noise::{NoiseChannels, NoiseSource};
use recede::scenario::build::{mhe as build_mhe, mpc as build_mpc_for, sensors};
use recede::scenario::run;
use recede::scenario::Scenario;
use recede::sim::LoopSettings;
use recede::solver::SolverSettings;
use std::hint::black_box;
use std::path::PathBuf;

fn reference_noise() -> NoiseSource {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/reference/closed_loop_seed_noise.csv");
    NoiseSource::replay_file(path, &NoiseChannels::seed()).expect("reference noise")
}

/// The seed scenario from the reference start, and one closed-loop run of it.
fn seed_run() -> (Scenario, recede::sim::RunOutput) {
    let mut scenario = Scenario::builtin("seed").expect("seed");
    scenario.start = vec![0.3, 0.2, 0.0];
    let out = run(&scenario, &mut reference_noise(), &LoopSettings::default()).expect("run");
    (scenario, out)
}

fn build_mpc(
    s: &Scenario,
    settings: SolverSettings,
) -> Result<recede::mpc::SeedMpc, recede::solver::SettingsError> {
    build_mpc_for(Discretized::new(Unicycle, s.dt, s.integrator), s, settings)
}

fn arr3(v: &[f64]) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

fn arr2(v: &[f64]) -> [f64; 2] {
    [v[0], v[1]]
}

fn mpc(c: &mut Criterion) {
    let (scenario, out) = seed_run();
    let mid = out.steps.len() / 2;
    let x_now = arr3(&out.steps[mid].estimate);
    let mut warm = build_mpc(&scenario, SolverSettings::default()).expect("mpc");
    for s in &out.steps[..mid] {
        warm.step(arr3(&s.estimate));
    }
    let mut group = c.benchmark_group("seed MPC (N = 30)");
    group.bench_function("warm", |b| {
        b.iter_batched(
            || warm.clone(),
            |mut m| black_box(m.step(x_now)),
            BatchSize::SmallInput,
        )
    });
    group.bench_function("cold", |b| {
        b.iter_batched(
            || {
                let mut m = warm.clone();
                m.reset();
                m
            },
            |mut m| black_box(m.step(x_now)),
            BatchSize::SmallInput,
        )
    });
    group.finish();

    let mut group = c.benchmark_group("cold MPC against N");
    group.sample_size(20);
    for n in [10usize, 30, 100, 300, 1000] {
        let mut s = scenario.clone();
        s.mpc.horizon = n;
        let m = build_mpc(&s, SolverSettings::default()).expect("mpc");
        group.bench_function(format!("N = {n}"), |b| {
            b.iter_batched(
                || m.clone(),
                |mut m| black_box(m.step([0.0, 0.0, 0.0])),
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

fn mhe(c: &mut Criterion) {
    let (scenario, out) = seed_run();
    let window = scenario.estimator.horizon;
    let mid = out.steps.len() / 2;
    // Replay the loop's estimator inputs up to `mid`, then time the next update.
    let build = |upto: usize| {
        let mut e = build_mhe::<_, 3, 2>(
            Discretized::new(Unicycle, scenario.dt, scenario.integrator),
            sensors(&scenario),
            &scenario,
            SolverSettings::default(),
        )
        .expect("mhe");
        e.start(arr3(&out.steps[0].estimate), &out.steps[0].measurement);
        for s in &out.steps[1..upto] {
            let prev = &out.steps[s.step - 1];
            let u = arr2(&prev.control_commanded);
            if s.step < window {
                e.observe_known(u, &s.measurement, arr3(&s.truth));
            } else {
                e.update(u, &s.measurement);
            }
        }
        e
    };
    let warm = build(mid);
    let first = build(window);
    let (u, y) = (
        arr2(&out.steps[mid - 1].control_commanded),
        out.steps[mid].measurement.clone(),
    );
    let (u0, y0) = (
        arr2(&out.steps[window - 1].control_commanded),
        out.steps[window].measurement.clone(),
    );
    let mut group = c.benchmark_group("seed MHE (N_MHE = 30)");
    group.bench_function("warm", |b| {
        b.iter_batched(
            || warm.clone(),
            |mut e| black_box(e.update(u, &y)),
            BatchSize::SmallInput,
        )
    });
    group.bench_function("cold (first window)", |b| {
        b.iter_batched(
            || first.clone(),
            |mut e| black_box(e.update(u0, &y0)),
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

fn closed_loop(c: &mut Criterion) {
    let (scenario, _) = seed_run();
    let mut group = c.benchmark_group("seed closed loop");
    group.sample_size(20);
    group.bench_function("91 steps, MPC + MHE", |b| {
        b.iter(|| {
            black_box(
                run(&scenario, &mut reference_noise(), &LoopSettings::default()).expect("run"),
            )
        })
    });
    let seed = Scenario::builtin("seed").expect("seed");
    group.bench_function("built-in seed scenario, seed 0", |b| {
        b.iter(|| {
            black_box(
                run(
                    &seed,
                    &mut seed.noise_source(0).expect("noise"),
                    &LoopSettings::default(),
                )
                .expect("run"),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, mpc, mhe, closed_loop);
criterion_main!(benches);
