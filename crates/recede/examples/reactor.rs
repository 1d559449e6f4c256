//! Haseltine & Rawlings (2005), example 1: the 2A -> B batch reactor where the EKF goes
//! wrong and a bounded MHE with a propagated arrival cost does not.
//!
//! ```sh
//! cargo run --release -p recede --example reactor -- [--seed S] [--steps K] [--json] [--csv FILE]
//!     [--arrival filtering|kalman|fixed] [--svg FILE]
//! ```
//!
//! State `x = [pA, pB]` (partial pressures), `dpA/dt = -2 k pA^2`, `dpB/dt = k pA^2`, sampled
//! exactly every `dt`: `pA+ = pA / (1 + 2 k dt pA)`, `pB+ = pB + (pA - pA+) / 2`, plus
//! additive process noise `w ~ N(0, Q)`. One sensor: the total pressure `y = pA + pB` with
//! noise of variance `R`. `k = 0.16`, `dt = 0.1`, `R = 0.01`, `Q = 1e-6 I`, true start
//! `[3, 1]`, a poor prior `[0.1, 4.5]` with `P0 = 36 I`.
//!
//! The MHE has a window of 10 samples, `x >= 0`, additive process noise as decision
//! variables (weight `Q^-1`), measurement weight `R^-1` and the filtering arrival cost
//! (covariance propagated along its own solution; `--arrival kalman` propagates the mean by
//! the same EKF step, `--arrival fixed` keeps the weight `P0^-1` as the seed does). The EKF has the same model, noise and
//! prior. Prints the estimation errors (the norm of the error at t = 0.5, 1, 2, 5, 10 s,
//! the RMS error over t in [2, 10] and [10, 30]) and the smallest pA each estimator
//! believed; `--csv FILE` writes the truth and both estimates at every sample, `--svg FILE`
//! a figure of them (pA and pB against time: truth, MHE, EKF).

use nalgebra::SMatrix;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use recede::ekf::ExtendedKalman;
use recede::mhe::{ArrivalCost, MovingHorizon};
use recede::model::{Measurement, Scalar, StepModel};
use recede::ocp::{Bounds, MheProblem};
use recede::solver::SolverSettings;
use std::fmt::Write as _;

const K: f64 = 0.16;
const DT: f64 = 0.1;
const R: f64 = 0.01;
const Q: f64 = 1e-6;
const WINDOW: usize = 10;

/// The exactly discretised reactor.
struct Reactor;

impl StepModel<2, 0> for Reactor {
    fn step<S: Scalar>(&self, x: &[S; 2], _u: &[S; 0]) -> [S; 2] {
        let pa = x[0] / (x[0] * (2.0 * K * DT) + 1.0);
        [pa, x[1] + (x[0] - pa) * 0.5]
    }
}

/// The total pressure.
struct Pressure;

impl Measurement<2> for Pressure {
    fn outputs(&self) -> usize {
        1
    }
    fn measure_into<S: Scalar>(&self, x: &[S; 2], y: &mut [S]) {
        y[0] = x[0] + x[1];
    }
}

#[derive(Default)]
struct Errors {
    /// `(t, |error|, pA estimate)` per sample.
    samples: Vec<(f64, f64, f64)>,
}

impl Errors {
    fn at(&self, t: f64) -> f64 {
        let k = (t / DT).round() as usize;
        self.samples.get(k).map_or(f64::NAN, |s| s.1)
    }
    fn rms(&self, from: f64, to: f64) -> f64 {
        let v: Vec<f64> = self
            .samples
            .iter()
            .filter(|s| s.0 >= from - 1e-9 && s.0 <= to + 1e-9)
            .map(|s| s.1 * s.1)
            .collect();
        if v.is_empty() {
            f64::NAN
        } else {
            (v.iter().sum::<f64>() / v.len() as f64).sqrt()
        }
    }
    fn min_pa(&self) -> f64 {
        self.samples
            .iter()
            .map(|s| s.2)
            .fold(f64::INFINITY, f64::min)
    }
    fn json(&self) -> String {
        let num = |v: f64| {
            if v.is_finite() {
                format!("{v:.6e}")
            } else {
                "null".into()
            }
        };
        format!(
            "{{\"err_t0_5\": {}, \"err_t1\": {}, \"err_t2\": {}, \"err_t5\": {}, \"err_t10\": {}, \"rms_2_10\": {}, \"rms_10_30\": {}, \"min_pA\": {}}}",
            num(self.at(0.5)),
            num(self.at(1.0)),
            num(self.at(2.0)),
            num(self.at(5.0)),
            num(self.at(10.0)),
            num(self.rms(2.0, 10.0)),
            num(self.rms(10.0, 30.0)),
            num(self.min_pa())
        )
    }
}

type Args = (u64, usize, bool, Option<String>, String, Option<String>);

fn parse_args() -> Result<Args, String> {
    let (mut seed, mut steps, mut json, mut csv) = (1u64, 300usize, false, None);
    let mut arrival = String::from("filtering");
    let mut svg = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seed" => {
                let v = args.next().ok_or("--seed needs a value")?;
                seed = v
                    .parse()
                    .map_err(|_| format!("--seed: not an integer: {v}"))?;
            }
            "--steps" => {
                let v = args.next().ok_or("--steps needs a value")?;
                steps = v
                    .parse()
                    .map_err(|_| format!("--steps: not an integer: {v}"))?;
            }
            "--json" => json = true,
            "--csv" => csv = Some(args.next().ok_or("--csv needs a file name")?),
            "--svg" => svg = Some(args.next().ok_or("--svg needs a file name")?),
            "--arrival" => {
                let v = args.next().ok_or("--arrival needs a value")?;
                if !["filtering", "kalman", "fixed"].contains(&v.as_str()) {
                    return Err(format!(
                        "--arrival: expected filtering, kalman or fixed, got {v}"
                    ));
                }
                arrival = v;
            }
            other => return Err(format!("unknown argument: {other}")),
        }
    }
    Ok((seed, steps, json, csv, arrival, svg))
}

fn main() {
    let (seed, steps, json, csv, arrival, svg) = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let prior = [0.1, 4.5];
    let p0 = SMatrix::<f64, 2, 2>::identity() * 36.0;

    let mut problem = MheProblem::new_additive(
        Reactor,
        Pressure,
        &[1.0 / R],
        SMatrix::<f64, 2, 2>::identity() / Q,
    )
    .expect("one weight for one output");
    problem.state_bounds = Bounds::new([0.0, 0.0], [f64::INFINITY; 2]);
    let mut mhe = MovingHorizon::new(problem, WINDOW, prior, SolverSettings::default())
        .expect("default settings are valid");
    let arrival = match arrival.as_str() {
        "kalman" => ArrivalCost::Kalman {
            mean: prior,
            covariance: p0,
        },
        "fixed" => ArrivalCost::Fixed {
            mean: prior,
            weight: [1.0 / 36.0; 2],
        },
        _ => ArrivalCost::Filtering {
            mean: prior,
            covariance: p0,
        },
    };
    mhe.set_arrival_cost(arrival)
        .expect("P0 is positive definite");
    let mut ekf = ExtendedKalman::new(Reactor, Pressure, prior, [36.0, 36.0], [], &[R.sqrt()])
        .expect("valid noise");
    ekf.set_process_noise(SMatrix::identity() * Q)
        .expect("Q is positive semidefinite");

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let wn = Normal::new(0.0, Q.sqrt()).expect("valid std");
    let vn = Normal::new(0.0, R.sqrt()).expect("valid std");
    let mut x = [3.0, 1.0];
    let (mut mhe_err, mut ekf_err) = (Errors::default(), Errors::default());
    let mut table = String::from("t,pA,pB,mhe_pA,mhe_pB,ekf_pA,ekf_pB\n");
    let mut fallbacks: Vec<String> = Vec::new();
    // Per sample: t, truth, MHE, EKF.
    let mut series: Vec<Sample> = Vec::new();
    for k in 0..=steps {
        if k > 0 {
            let next = Reactor.step(&x, &[]);
            x = [next[0] + wn.sample(&mut rng), next[1] + wn.sample(&mut rng)];
        }
        let y = [x[0] + x[1] + vn.sample(&mut rng)];
        if k == 0 {
            mhe.push_first(&y).expect("one output");
        } else {
            mhe.push([], &y).expect("one output");
            if ekf.predict(&[]).is_err() {
                eprintln!("EKF prediction failed at step {k}");
            }
        }
        if ekf.update(&y).is_err() {
            eprintln!("EKF update failed at step {k}");
        }
        let step = mhe.solve(None);
        if step.fallback {
            fallbacks.push(format!("{k} ({:?})", step.info.status));
        }
        let (xm, xe) = (step.estimate, ekf.state());
        let t = k as f64 * DT;
        let norm = |e: [f64; 2]| ((e[0] - x[0]).powi(2) + (e[1] - x[1]).powi(2)).sqrt();
        mhe_err.samples.push((t, norm(xm), xm[0]));
        ekf_err.samples.push((t, norm(xe), xe[0]));
        series.push((t, x, xm, xe));
        let _ = writeln!(
            table,
            "{t:.1},{},{},{},{},{},{}",
            x[0], x[1], xm[0], xm[1], xe[0], xe[1]
        );
    }
    if let Some(path) = csv {
        if let Err(e) = std::fs::write(&path, &table) {
            eprintln!("error: --csv {path}: {e}");
            std::process::exit(2);
        }
    }
    if let Some(path) = svg {
        if let Err(e) = std::fs::write(&path, figure(&series, seed)) {
            eprintln!("error: --svg {path}: {e}");
            std::process::exit(2);
        }
    }
    if json {
        println!(
            "{{\"mhe\": {}, \"ekf\": {}}}",
            mhe_err.json(),
            ekf_err.json()
        );
    } else {
        println!(
            "Haseltine & Rawlings example 1, seed {seed}, {steps} steps; MHE fallbacks to the model prediction at steps: [{}]",
            fallbacks.join(", ")
        );
        println!("             err_t0.5  err_t1    err_t2    err_t5    err_t10   rms_2_10  rms_10_30 min_pA");
        for (name, e) in [("MHE (N=10)", &mhe_err), ("EKF", &ekf_err)] {
            println!(
                "{name:<12} {:<9.4} {:<9.4} {:<9.4} {:<9.4} {:<9.4} {:<9.4} {:<9.4} {:.4}",
                e.at(0.5),
                e.at(1.0),
                e.at(2.0),
                e.at(5.0),
                e.at(10.0),
                e.rms(2.0, 10.0),
                e.rms(10.0, 30.0),
                e.min_pa()
            );
        }
    }
}

/// Two panels (pA, pB against t): truth black, MHE blue, EKF red, as a plain SVG.
/// One sample of the figure: t, truth, MHE estimate, EKF estimate.
type Sample = (f64, [f64; 2], [f64; 2], [f64; 2]);

fn figure(series: &[Sample], seed: u64) -> String {
    let (w, h, pad) = (720.0, 260.0, 50.0);
    let t_max = series.last().map_or(1.0, |s| s.0).max(1e-9);
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
        2.0 * h
    );
    for (panel, name) in ["pA", "pB"].iter().enumerate() {
        let top = panel as f64 * h;
        let values = series
            .iter()
            .flat_map(|s| [s.1[panel], s.2[panel], s.3[panel]]);
        let (lo, hi) = values.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
        let hi = if hi > lo { hi } else { lo + 1.0 };
        let px = |t: f64| pad + (w - 2.0 * pad) * t / t_max;
        let py = |v: f64| top + h - pad * 0.6 - (h - pad * 1.2) * (v - lo) / (hi - lo);
        let _ = writeln!(
            svg,
            "<line x1=\"{pad}\" y1=\"{0:.1}\" x2=\"{1:.1}\" y2=\"{0:.1}\" stroke=\"#999\"/>",
            py(0.0),
            w - pad
        );
        let _ = writeln!(
            svg,
            "<text x=\"8\" y=\"{:.1}\">{name}</text><text x=\"{:.1}\" y=\"{:.1}\">{hi:.2}</text><text x=\"{:.1}\" y=\"{:.1}\">{lo:.2}</text>",
            top + h / 2.0,
            pad - 45.0,
            py(hi) + 4.0,
            pad - 45.0,
            py(lo)
        );
        for (pick, colour) in [(0usize, "black"), (1, "#1f5fbf"), (2, "#d03030")] {
            let points: Vec<String> = series
                .iter()
                .map(|s| {
                    let v = [s.1, s.2, s.3][pick][panel];
                    format!("{:.1},{:.1}", px(s.0), py(v))
                })
                .collect();
            let _ = writeln!(
                svg,
                "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\" points=\"{}\"/>",
                points.join(" ")
            );
        }
    }
    let _ = writeln!(
        svg,
        "<text x=\"{pad}\" y=\"16\">2A -> B reactor, seed {seed}: truth (black), MHE N = 10 (blue), EKF (red); t from 0 to {t_max:.0} s</text>\n</svg>"
    );
    svg
}
