//! The seed scenario's estimators side by side on the same data: the seed's MHE (fixed
//! arrival weight), the MHE with the propagated arrival cost (filtering, Kalman and
//! smoothing updates), and the EKF.
//!
//! ```sh
//! cargo run --release -p recede --example mhe_vs_ekf -- [--seeds N]
//! ```
//!
//! For each seed the seed scenario's closed loop runs once with the growing start-up (noisy
//! measurements from the first one on); its truth, measurements and commanded controls are
//! then replayed through every estimator, from the scenario's start and prior. Prints the
//! RMS error in px, py and theta over the steps after the first window (k >= 30), pooled
//! over the seeds, and the median and 90th percentile of the MHE solve times; last, the
//! posterior Cramér-Rao bound along the same true trajectories (RMS of `sqrt(diag P)`),
//! and what that bound costs `recede montecarlo` per run against the closed-loop run.

use nalgebra::SMatrix;
use recede::ekf::Ekf;
use recede::estimation_limit::{posterior_cramer_rao, TrueNoise};
use recede::mhe::{ArrivalCost, Mhe};
use recede::model::Measurement;
use recede::model::{wrap_angle, Discretized, RangeBearing, Unicycle};
use recede::ocp::{Bounds, EstimationOcp};
use recede::scenario::run;
use recede::scenario::{Scenario, Startup};
use recede::sim::LoopSettings;
use recede::solver::SolverSettings;

/// The first `N` entries of a scenario vector (validated to have them).
fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v[i])
}

/// One run's data: truth, measurement and commanded control per step.
struct Data {
    truth: Vec<[f64; 3]>,
    y: Vec<[f64; 2]>,
    u: Vec<[f64; 2]>,
    applied: Vec<[f64; 2]>,
}

#[derive(Clone, Copy, PartialEq)]
enum Variant {
    /// The seed's weights (inverse std) and fixed diagonal arrival weight.
    SeedFixed,
    /// The seed's weights, the arrival covariance propagated.
    SeedFiltering,
    /// Inverse-covariance weights, the arrival covariance propagated.
    Filtering,
    /// Inverse-covariance weights, mean and covariance by the EKF step.
    Kalman,
    /// Inverse-covariance weights, the smoothing update (smoothed mean less the
    /// measurements counted twice).
    Smoothing,
}

fn mhe(s: &Scenario, v: Variant) -> Mhe<Unicycle, RangeBearing, 3, 2> {
    let model = Discretized::new(Unicycle, s.dt, s.integrator);
    let inv_cov = |std: f64| 1.0 / (std * std);
    let (vw, ww): (Vec<f64>, [f64; 2]) = match v {
        Variant::SeedFixed | Variant::SeedFiltering => {
            (s.measurement_weight(), arr(&s.control_noise_weight()))
        }
        _ => (
            s.sensor_std().iter().map(|&x| inv_cov(x)).collect(),
            arr::<2>(&s.noise.actuator_std).map(inv_cov),
        ),
    };
    let mut ocp = EstimationOcp::new(model, RangeBearing::default(), &vw, ww).expect("2 weights");
    let e = &s.estimator;
    ocp.state_bounds = Bounds::new(arr(&e.state_lower), arr(&e.state_upper));
    ocp.control_bounds = Bounds::new(arr(&e.control_lower), arr(&e.control_upper));
    let start: [f64; 3] = arr(&s.start);
    let mut m = Mhe::new(ocp, s.estimator.horizon, start, SolverSettings::default())
        .expect("valid settings");
    let seed_p: [f64; 3] = arr(&s.prior_weight());
    let prior_var = arr::<3>(&s.estimator.prior_std).map(|x| x * x);
    let arrival = match v {
        Variant::SeedFixed => ArrivalCost::Fixed {
            mean: start,
            weight: seed_p,
        },
        Variant::SeedFiltering => ArrivalCost::Filtering {
            mean: start,
            covariance: SMatrix::from_diagonal(&seed_p.map(|p| 1.0 / p).into()),
        },
        Variant::Filtering | Variant::Kalman | Variant::Smoothing => {
            let covariance = SMatrix::from_diagonal(&prior_var.into());
            match v {
                Variant::Kalman => ArrivalCost::Kalman {
                    mean: start,
                    covariance,
                },
                Variant::Smoothing => ArrivalCost::Smoothing {
                    mean: start,
                    covariance,
                },
                _ => ArrivalCost::Filtering {
                    mean: start,
                    covariance,
                },
            }
        }
    };
    m.set_arrival_cost(arrival).expect("positive prior");
    m
}

/// Squared errors (px, py, theta) for k >= skip, and the solve times.
fn replay_mhe(s: &Scenario, v: Variant, d: &Data, skip: usize) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut m = mhe(s, v);
    let mut errs = Vec::new();
    let mut times = Vec::new();
    for k in 0..d.truth.len() {
        if k == 0 {
            m.push_first(&d.y[0]).expect("2 outputs");
        } else {
            m.push(d.u[k - 1], &d.y[k]).expect("2 outputs");
        }
        let step = m.solve(None);
        times.push(step.info.solve_time.as_secs_f64());
        if k >= skip {
            errs.push(sq_err(&step.estimate, &d.truth[k]));
        }
    }
    (errs, times)
}

fn replay_ekf(s: &Scenario, d: &Data, skip: usize) -> Vec<[f64; 3]> {
    let model = Discretized::new(Unicycle, s.dt, s.integrator);
    let mut ekf = Ekf::new(
        model,
        RangeBearing::default(),
        arr(&s.start),
        arr::<3>(&s.estimator.prior_std).map(|x| x * x),
        arr(&s.noise.actuator_std),
        &s.sensor_std(),
    )
    .expect("valid noise");
    let mut errs = Vec::new();
    for k in 0..d.truth.len() {
        if k > 0 {
            let _ = ekf.predict(&d.u[k - 1]);
        }
        let _ = ekf.update(&d.y[k]);
        if k >= skip {
            errs.push(sq_err(&ekf.state(), &d.truth[k]));
        }
    }
    errs
}

/// The bound's variances (px, py, theta) for k >= skip along the run's truth.
fn limit(s: &Scenario, d: &Data, skip: usize) -> Vec<[f64; 3]> {
    let model = Discretized::new(Unicycle, s.dt, s.integrator);
    let sensor = RangeBearing::default();
    let mut flags = vec![true; 2 * d.y.len()];
    for (k, y) in d.y.iter().enumerate() {
        Measurement::<3>::informative(&sensor, y, &mut flags[2 * k..2 * k + 2]);
    }
    let noise = TrueNoise {
        actuator: SMatrix::from_diagonal(&arr::<2>(&s.noise.actuator_std).map(|x| x * x).into()),
        additive: SMatrix::zeros(),
        sensor: s.sensor_std().iter().map(|x| x * x).collect(),
    };
    let prior = SMatrix::from_diagonal(&arr::<3>(&s.estimator.prior_std).map(|x| x * x).into());
    let n = d.truth.len();
    let p = posterior_cramer_rao(
        &model,
        &sensor,
        &d.truth,
        &d.applied[..n - 1],
        &flags,
        &noise,
        prior,
    )
    .expect("a finite bound");
    p.iter()
        .skip(skip)
        .map(|p| [p[(0, 0)], p[(1, 1)], p[(2, 2)]])
        .collect()
}

fn sq_err(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        (a[0] - b[0]).powi(2),
        (a[1] - b[1]).powi(2),
        wrap_angle(a[2] - b[2]).powi(2),
    ]
}

fn rms(errs: &[[f64; 3]]) -> [f64; 3] {
    let n = errs.len().max(1) as f64;
    std::array::from_fn(|i| (errs.iter().map(|e| e[i]).sum::<f64>() / n).sqrt())
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let mut seeds = 20u64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match (a.as_str(), args.next().map(|v| v.parse::<u64>())) {
            ("--seeds", Some(Ok(n))) if n > 0 => seeds = n,
            _ => {
                eprintln!("usage: mhe_vs_ekf [--seeds N] (N > 0)");
                std::process::exit(2);
            }
        }
    }
    let mut s = Scenario::builtin("seed").expect("built-in");
    s.estimator.startup = Startup::Growing;
    let skip = s.estimator.horizon;
    let variants = [
        ("MHE seed (fixed arrival, inverse_std)", Variant::SeedFixed),
        ("MHE filtering arrival, inverse_std", Variant::SeedFiltering),
        ("MHE filtering arrival, inverse_cov", Variant::Filtering),
        ("MHE kalman arrival, inverse_cov", Variant::Kalman),
        ("MHE smoothing arrival, inverse_cov", Variant::Smoothing),
    ];
    let mut errs: Vec<Vec<[f64; 3]>> = vec![Vec::new(); variants.len() + 1];
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
    let mut bound: Vec<[f64; 3]> = Vec::new();
    // Wall time of a closed-loop run and of the Monte Carlo's bound along it (what
    // `recede montecarlo` adds per run), s.
    let (mut run_times, mut bound_times) = (Vec::new(), Vec::new());
    for seed in 1..=seeds {
        let mut noise = s.noise_source(seed).expect("noise");
        let started = std::time::Instant::now();
        let out = run(&s, &mut noise, &LoopSettings::default()).expect("run");
        run_times.push(started.elapsed().as_secs_f64());
        let started = std::time::Instant::now();
        let b = recede::montecarlo::cramer_rao_bound(&s, &out);
        bound_times.push(started.elapsed().as_secs_f64());
        assert!(b.is_some(), "a bound for every run");
        let d = Data {
            truth: out.steps.iter().map(|r| arr(&r.truth)).collect(),
            y: out.steps.iter().map(|r| arr(&r.measurement)).collect(),
            u: out
                .steps
                .iter()
                .map(|r| arr(&r.control_commanded))
                .collect(),
            applied: out.steps.iter().map(|r| arr(&r.control_applied)).collect(),
        };
        bound.extend(limit(&s, &d, skip));
        for (i, (_, v)) in variants.iter().enumerate() {
            let (e, t) = replay_mhe(&s, *v, &d, skip);
            errs[i].extend(e);
            times[i].extend(t);
        }
        errs[variants.len()].extend(replay_ekf(&s, &d, skip));
    }
    println!("seed scenario, growing start-up, {seeds} seeds, RMS error over k >= {skip}");
    println!(
        "{:<40} {:>9} {:>9} {:>11} {:>10} {:>10}",
        "estimator", "px mm", "py mm", "theta mrad", "median us", "p90 us"
    );
    for (i, (name, _)) in variants.iter().enumerate() {
        let r = rms(&errs[i]);
        println!(
            "{name:<40} {:>9.2} {:>9.2} {:>11.2} {:>10.1} {:>10.1}",
            r[0] * 1e3,
            r[1] * 1e3,
            r[2] * 1e3,
            percentile(&mut times[i], 0.5) * 1e6,
            percentile(&mut times[i], 0.9) * 1e6
        );
    }
    let r = rms(&errs[variants.len()]);
    println!(
        "{:<40} {:>9.2} {:>9.2} {:>11.2}",
        "EKF",
        r[0] * 1e3,
        r[1] * 1e3,
        r[2] * 1e3
    );
    println!(
        "closed-loop run, median {:.1} ms; its bound in recede montecarlo, median {:.1} us",
        percentile(&mut run_times, 0.5) * 1e3,
        percentile(&mut bound_times, 0.5) * 1e6
    );
    let b = rms(&bound);
    println!(
        "{:<40} {:>9.2} {:>9.2} {:>11.2}",
        "posterior Cramer-Rao bound",
        b[0] * 1e3,
        b[1] * 1e3,
        b[2] * 1e3
    );
}
