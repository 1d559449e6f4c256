//! Estimators of a unicycle scenario side by side on the same data, without the closed
//! loop's feedback: each seed's closed loop runs once (with the scenario's own estimator),
//! and its commanded controls and measurements are replayed through every variant.
//!
//! ```sh
//! cargo run --release -p recede --example estimator_replay -- SCENARIO.toml SEEDS VARIANT...
//! ```
//!
//! A variant is `ekf`, or `mhe` followed by `+`-joined changes to the scenario's estimator:
//! `openu` (no control bounds), `opentheta` (no heading bound), `openx` (no state bounds),
//! `mpcu` (the MPC's control bounds), `mpcxy` (the MPC's px, py bounds), `halftheta` (theta
//! in [-pi/2, pi/2]) (these three put the presets' bounds back), `wideK` (the MPC's control
//! bounds widened by K actuator std), `hN` (window N), `arrival=KIND`, `tolX` (solver
//! tolerance X). The first variant is the
//! baseline of the paired differences. Prints per variant the mean over the seeds of the
//! per-run RMSE (px, py in mm, theta in mrad; every step after the first), the paired
//! difference to the baseline with its standard error, and the fallbacks; with
//! `--saturation`, also how often the commanded control sat on its bound; with `--per-step`
//! the RMS error over the seeds at each step; with `--prior-draw` the estimators start from
//! a draw of their prior about the true start instead of the true start itself.

use recede::estimator::Estimator;
use recede::model::{wrap_angle, Discretized, Unicycle};
use recede::scenario::build::{estimator, try_sensors};
use recede::scenario::{run, ArrivalKind, EstimatorKind, Scenario};
use recede::sim::LoopSettings;

/// The scenario with one variant's changes to its estimator.
fn variant(base: &Scenario, spec: &str) -> (Scenario, SolverTweak) {
    let mut s = base.clone();
    let mut tweak = SolverTweak::default();
    let mut parts = spec.split('+');
    match parts.next() {
        Some("ekf") => s.estimator.kind = EstimatorKind::Ekf,
        Some("mhe") => s.estimator.kind = EstimatorKind::Mhe,
        other => panic!("a variant starts with mhe or ekf, got {other:?}"),
    }
    let e = &mut s.estimator;
    for p in parts {
        if p == "openu" {
            e.control_lower
                .iter_mut()
                .for_each(|v| *v = f64::NEG_INFINITY);
            e.control_upper.iter_mut().for_each(|v| *v = f64::INFINITY);
        } else if let Some(k) = p.strip_prefix("wide") {
            // The MPC's control bounds widened by k actuator std.
            let k: f64 = k.parse().expect("a number of std");
            for i in 0..e.control_lower.len() {
                let w = k * s.noise.actuator_std[i];
                e.control_lower[i] = s.mpc.control_lower[i] - w;
                e.control_upper[i] = s.mpc.control_upper[i] + w;
            }
        } else if p == "mpcu" {
            e.control_lower = s.mpc.control_lower.clone();
            e.control_upper = s.mpc.control_upper.clone();
        } else if p == "mpcxy" {
            for i in 0..2 {
                e.state_lower[i] = s.mpc.state_lower[i];
                e.state_upper[i] = s.mpc.state_upper[i];
            }
        } else if p == "halftheta" {
            e.state_lower[2] = -std::f64::consts::FRAC_PI_2;
            e.state_upper[2] = std::f64::consts::FRAC_PI_2;
        } else if p == "opentheta" {
            e.state_lower[2] = f64::NEG_INFINITY;
            e.state_upper[2] = f64::INFINITY;
        } else if p == "openx" {
            e.state_lower
                .iter_mut()
                .for_each(|v| *v = f64::NEG_INFINITY);
            e.state_upper.iter_mut().for_each(|v| *v = f64::INFINITY);
        } else if let Some(n) = p.strip_prefix("arrival=") {
            e.arrival = Some(match n {
                "none" => ArrivalKind::None,
                "fixed" => ArrivalKind::Fixed,
                "filtering" => ArrivalKind::Filtering,
                "kalman" => ArrivalKind::Kalman,
                "smoothing" => ArrivalKind::Smoothing,
                _ => panic!("unknown arrival {n}"),
            });
        } else if let Some(t) = p.strip_prefix("tol") {
            tweak.tolerance = Some(t.parse().expect("a tolerance"));
        } else if let Some(n) = p.strip_prefix('h') {
            e.horizon = n.parse().expect("a window length");
        } else {
            panic!("unknown change {p}");
        }
    }
    s.validate().expect("the variant is valid");
    (s, tweak)
}

#[derive(Default, Clone, Copy)]
struct SolverTweak {
    tolerance: Option<f64>,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let saturation = args.iter().any(|a| a == "--saturation");
    let per_step = args.iter().any(|a| a == "--per-step");
    let prior_draw = args.iter().any(|a| a == "--prior-draw");
    let args: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let base = Scenario::from_file(args[0]).expect("a scenario file");
    let seeds: u64 = args[1].parse().expect("a number of seeds");
    let specs: Vec<&str> = args[2..].iter().map(|s| s.as_str()).collect();
    let variants: Vec<(Scenario, SolverTweak)> = specs.iter().map(|v| variant(&base, v)).collect();
    let sensors = try_sensors(&base).expect("sensors");
    // rmse[v][seed] = [px, py, theta]
    let mut rmse = vec![Vec::new(); variants.len()];
    let mut fallbacks = vec![0usize; variants.len()];
    let mut max_iter = vec![0usize; variants.len()];
    // by_step[v][k] = (sum of squared errors per state, count) at step k + 1.
    let mut by_step = vec![Vec::<([f64; 3], usize)>::new(); variants.len()];
    let mut statuses = vec![std::collections::BTreeMap::<String, usize>::new(); variants.len()];
    let (mut sat_v, mut sat_w, mut total) = (0usize, 0usize, 0usize);
    let mc = &base.mpc;
    for seed in 0..seeds {
        let mut noise = base.noise_source(seed).expect("noise");
        let rec = run(&base, &mut noise, &LoopSettings::default()).expect("a run");
        let steps = &rec.steps;
        for st in steps {
            total += 1;
            let u = &st.control_commanded;
            sat_v += usize::from(
                u[0] >= mc.control_upper[0] - 1e-9 || u[0] <= mc.control_lower[0] + 1e-9,
            );
            sat_w += usize::from(
                u[1] >= mc.control_upper[1] - 1e-9 || u[1] <= mc.control_lower[1] + 1e-9,
            );
        }
        // With --prior-draw every estimator starts from the same draw of its prior about the
        // true start (as if the truth had been drawn from the prior), not from the truth.
        let offset: [f64; 3] = if prior_draw {
            let mut state = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let mut uniform = || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            std::array::from_fn(|i| {
                let (a, b) = (uniform(), uniform());
                base.estimator.prior_std[i]
                    * (-2.0 * a.ln()).sqrt()
                    * (std::f64::consts::TAU * b).cos()
            })
        } else {
            [0.0; 3]
        };
        for (vi, (s, tweak)) in variants.iter().enumerate() {
            let mut s = s.clone();
            for (x, d) in s.start.iter_mut().zip(offset) {
                *x += d;
            }
            let s = &s;
            let mut settings = LoopSettings::default().estimator;
            if let Some(t) = tweak.tolerance {
                settings.tolerance = t;
            }
            let mut est: Box<dyn Estimator<3, 2> + Send> = estimator(
                Discretized::new(Unicycle, s.dt, s.integrator),
                sensors.clone(),
                s,
                settings,
            )
            .expect("an estimator");
            let x0: [f64; 3] = std::array::from_fn(|i| s.start[i]);
            est.start(x0, &steps[0].measurement);
            let mut sq = [0.0; 3];
            let mut count = 0;
            for k in 0..steps.len() - 1 {
                let u: [f64; 2] = std::array::from_fn(|i| steps[k].control_commanded[i]);
                let out = est.update(u, &steps[k + 1].measurement);
                fallbacks[vi] += usize::from(out.fallback);
                *statuses[vi].entry(out.outcome.to_string()).or_default() += 1;
                max_iter[vi] = max_iter[vi].max(out.iterations);
                let t = &steps[k + 1].truth;
                if by_step[vi].len() <= k {
                    by_step[vi].push(([0.0; 3], 0));
                }
                for i in 0..3 {
                    let d = out.estimate[i] - t[i];
                    let d = if i == 2 { wrap_angle(d) } else { d };
                    sq[i] += d * d;
                    by_step[vi][k].0[i] += d * d;
                }
                by_step[vi][k].1 += 1;
                count += 1;
            }
            rmse[vi].push(sq.map(|v| (v / count.max(1) as f64).sqrt() * 1e3));
        }
    }
    if saturation {
        println!(
            "commanded control on its bound: v {:.1} %, omega {:.1} % of {} steps",
            100.0 * sat_v as f64 / total as f64,
            100.0 * sat_w as f64 / total as f64,
            total
        );
    }
    if per_step {
        // RMS over the seeds at each step (px, py in mm, theta in mrad), every 2nd step.
        for k in (0..by_step[0].len()).step_by(2).take(40) {
            let mut line = format!("step {:3}", k + 1);
            for v in &by_step {
                if let Some((sq, c)) = v.get(k) {
                    let r = sq.map(|x| (x / *c as f64).sqrt() * 1e3);
                    line += &format!(" | {:7.2} {:7.2} {:7.2}", r[0], r[1], r[2]);
                }
            }
            println!("{line}");
        }
    }
    let n = seeds as f64;
    for (vi, spec) in specs.iter().enumerate() {
        let mut line = format!("{spec:40}");
        for i in 0..3 {
            let mean = rmse[vi].iter().map(|r| r[i]).sum::<f64>() / n;
            let d: Vec<f64> = (0..seeds as usize)
                .map(|s| rmse[vi][s][i] - rmse[0][s][i])
                .collect();
            let md = d.iter().sum::<f64>() / n;
            let sd = (d.iter().map(|x| (x - md).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
            line += &format!("  {mean:8.4} ({md:+.4} +- {:.4})", sd / n.sqrt());
        }
        line += &format!("  fallbacks {} max_iter {}", fallbacks[vi], max_iter[vi]);
        let odd: Vec<String> = statuses[vi]
            .iter()
            .filter(|(k, _)| k.as_str() != "converged" && k.as_str() != "filtered")
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        if !odd.is_empty() {
            line += &format!("  [{}]", odd.join(", "));
        }
        println!("{line}");
    }
}
