//! recede side by side with CasADi + IPOPT and CasADi + fatrop, measured in one run.
//!
//! ```sh
//! cargo run --release -p recede --example compare
//! ```
//!
//! Runs the seed closed loop (start `[0.3, 0.2, 0]`, the reference noise sequence, solver
//! tolerance 1e-8) through recede, then `reference/regenerate.sh --bench` (the same loop in
//! CasADi with IPOPT and with fatrop, same tolerance), and prints median solve times, whole
//! loop times and the ratios; then a cold MPC solve against the horizon N; then the acados
//! getting-started problem, the pendulum on a cart (`support/cart_pendulum.rs`, RK4, with
//! automatic derivatives and with the whole step's generated ones): a cold swing-up and a
//! 100-step warm-started closed loop, recede against CasADi + IPOPT and CasADi + fatrop (`reference/cases_pendulum.py`, same
//! formulation, tolerance 1e-8). Without the Python reference (no network to install
//! CasADi) it prints recede's numbers alone.

mod support {
    pub mod cart_pendulum;
}

use recede::model::{Discretized, Dynamics, Unicycle};
use recede::noise::{NoiseChannels, NoiseSource};
use recede::ocp::{Ocp, TrackingOcp};
use recede::scenario::build::mpc as build_mpc;
use recede::scenario::run;
use recede::scenario::Scenario;
use recede::sim::LoopSettings;
use recede::solver::{Solver, SolverSettings};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

struct LoopTimes {
    mpc: f64,
    mhe: f64,
    whole: f64,
    steps: usize,
}

fn recede_loop(root: &Path, repeats: usize) -> LoopTimes {
    let mut scenario = Scenario::builtin("seed").expect("built-in seed");
    scenario.start = vec![0.3, 0.2, 0.0];
    let noise_file = root.join("crates/recede/tests/data/reference/closed_loop_seed_noise.csv");
    let (mut mpc, mut mhe, mut whole) = (Vec::new(), Vec::new(), Vec::new());
    let mut steps = 0;
    for _ in 0..repeats {
        let mut noise = NoiseSource::replay_file(&noise_file, &NoiseChannels::seed())
            .expect("reference noise file");
        let t = Instant::now();
        let out = run(&scenario, &mut noise, &LoopSettings::default()).expect("seed run");
        whole.push(t.elapsed().as_secs_f64());
        mpc.push(out.summary.mpc_time.median);
        mhe.push(out.summary.estimator_time.median);
        steps = out.steps.len();
    }
    LoopTimes {
        mpc: median(mpc),
        mhe: median(mhe),
        whole: median(whole),
        steps,
    }
}

fn recede_cold_mpc(n: usize, repeats: usize) -> (f64, usize) {
    let mut scenario = Scenario::builtin("seed").expect("built-in seed");
    scenario.mpc.horizon = n;
    let mut mpc = build_mpc::<_, 3, 2>(
        Discretized::new(Unicycle, scenario.dt, scenario.integrator),
        &scenario,
        SolverSettings::default(),
    )
    .expect("mpc");
    let mut times = Vec::new();
    let mut iterations = 0;
    for _ in 0..repeats {
        mpc.reset();
        let out = mpc.step([0.0, 0.0, 0.0]);
        assert!(out.info.status.is_converged(), "N = {n}: {:?}", out.info);
        times.push(out.info.solve_time.as_secs_f64());
        iterations = out.info.iterations;
    }
    (median(times), iterations)
}

/// recede on the pendulum swing-up: cold solves and a warm-started closed loop.
struct PendulumTimes {
    cold: f64,
    cold_iterations: usize,
    objective: f64,
    warm: f64,
    warm_max: f64,
    warm_iterations: usize,
}

fn recede_pendulum<M: Dynamics<4, 1>>(
    mut ocp: TrackingOcp<Discretized<M>, 4, 1>,
    repeats: usize,
) -> PendulumTimes {
    use support::cart_pendulum::X0;
    let settings = SolverSettings {
        tolerance: 1e-8,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<4, 1>::new(ocp.horizon(), 0, settings).expect("settings");
    let mut cold = Vec::new();
    let (mut cold_iterations, mut objective) = (0, f64::NAN);
    for _ in 0..repeats {
        solver.initialize_constant(&ocp, X0, [0.0]);
        let info = solver.solve(&ocp);
        assert!(info.status.is_converged(), "pendulum: {info:?}");
        cold.push(info.solve_time.as_secs_f64());
        (cold_iterations, objective) = (info.iterations, info.objective);
    }
    let (mut warm, mut iterations) = (Vec::new(), Vec::new());
    let mut x = X0;
    solver.initialize_constant(&ocp, x, [0.0]);
    for step in 0..100 {
        ocp.initial_state = x;
        if step > 0 {
            solver.iterate_mut().shift(None);
        }
        let info = solver.solve(&ocp);
        warm.push(info.solve_time.as_secs_f64());
        iterations.push(info.iterations as f64);
        x = ocp.model.step(&x, &solver.iterate().control(0));
    }
    PendulumTimes {
        cold: median(cold),
        cold_iterations,
        objective,
        warm_max: warm.iter().copied().fold(0.0, f64::max),
        warm: median(warm),
        warm_iterations: median(iterations) as usize,
    }
}

fn python_bench(root: &Path) -> Option<Value> {
    let script = root.join("reference/regenerate.sh");
    eprintln!(
        "running {} --bench (CasADi + IPOPT, CasADi + fatrop) ...",
        script.display()
    );
    let out = Command::new("bash")
        .arg(&script)
        .arg("--bench")
        .output()
        .ok()?;
    if !out.status.success() {
        eprintln!(
            "the CasADi reference did not run: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        return None;
    }
    serde_json::from_slice(&out.stdout).ok()
}

fn us(s: f64) -> String {
    if s >= 1e-3 {
        format!("{:9.3} ms", s * 1e3)
    } else {
        format!("{:9.1} us", s * 1e6)
    }
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let repeats: usize = std::env::var("REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(21);
    let ours = recede_loop(&root, repeats);
    let reference = python_bench(&root);

    println!(
        "\nseed closed loop ({} steps), medians over repeated runs, tolerance 1e-8",
        ours.steps
    );
    println!(
        "{:<18} {:>13} {:>13} {:>13}",
        "", "MPC solve", "MHE solve", "whole loop"
    );
    println!(
        "{:<18} {} {} {}",
        "recede",
        us(ours.mpc),
        us(ours.mhe),
        us(ours.whole)
    );
    if let Some(r) = &reference {
        for name in ["ipopt", "fatrop"] {
            let get = |k: &str| r[name][k].as_f64().unwrap_or(f64::NAN);
            let (m, h, l) = (get("mpc_median_s"), get("mhe_median_s"), get("loop_s"));
            println!(
                "{:<18} {} {} {}",
                format!("CasADi + {name}"),
                us(m),
                us(h),
                us(l)
            );
            println!(
                "{:<18} {:>12.0}x {:>12.0}x {:>12.0}x",
                format!("  recede speed-up"),
                m / ours.mpc,
                h / ours.mhe,
                l / ours.whole
            );
        }
    }

    println!("\ncold MPC solve from [0, 0, 0] against the horizon N (medians of 5)");
    println!(
        "{:>6} {:>13} {:>6} {:>13} {:>6} {:>9}",
        "N", "recede", "iter", "IPOPT", "iter", "speed-up"
    );
    for n in [10usize, 30, 100, 300, 1000] {
        let (t, it) = recede_cold_mpc(n, 5);
        let ip = reference
            .as_ref()
            .and_then(|r| r["mpc_vs_n"][n.to_string()]["median_s"].as_f64());
        let ip_it = reference
            .as_ref()
            .and_then(|r| r["mpc_vs_n"][n.to_string()]["iterations"].as_u64());
        match (ip, ip_it) {
            (Some(ip), Some(ip_it)) => println!(
                "{n:>6} {} {it:>6} {} {ip_it:>6} {:>8.0}x",
                us(t),
                us(ip),
                ip / t
            ),
            _ => println!("{n:>6} {} {it:>6}", us(t)),
        }
    }

    use support::cart_pendulum::{swing_up, swing_up_with, GeneratedCartPendulum};
    let ours = recede_pendulum(swing_up(), repeats);
    let generated = recede_pendulum(swing_up_with(GeneratedCartPendulum), repeats);
    println!("\npendulum on a cart (acados getting-started problem), tolerance 1e-8");
    println!(
        "{:<20} {:>13} {:>6} {:>16} {:>13} {:>13} {:>6}",
        "", "cold", "iter", "objective", "warm median", "warm max", "iter"
    );
    for (name, t) in [("recede", &ours), ("recede, generated", &generated)] {
        println!(
            "{:<20} {} {:>6} {:>16.7} {} {} {:>6}",
            name,
            us(t.cold),
            t.cold_iterations,
            t.objective,
            us(t.warm),
            us(t.warm_max),
            t.warm_iterations
        );
    }
    if let Some(r) = &reference {
        for name in ["ipopt", "fatrop"] {
            let p = &r["pendulum"][name];
            let get = |k: &str| p[k].as_f64().unwrap_or(f64::NAN);
            println!(
                "{:<20} {} {:>6} {:>16.7} {} {} {:>6}",
                format!("CasADi + {name}"),
                us(get("cold_median_s")),
                get("cold_iterations"),
                get("objective"),
                us(get("warm_median_s")),
                us(get("warm_max_s")),
                get("warm_median_iterations")
            );
            for (name, t) in [("  recede", &ours), ("  generated", &generated)] {
                println!(
                    "{:<20} {:>12.1}x {:>6} {:>16} {:>12.1}x",
                    format!("{name} speed-up"),
                    get("cold_median_s") / t.cold,
                    "",
                    "",
                    get("warm_median_s") / t.warm
                );
            }
        }
    }
}
