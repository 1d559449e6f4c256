//! Runs the seed closed loop a few times and prints solve-time medians and the loop time.
//!
//! `cargo run --release -p recede --example seed_loop`

use recede::scenario::run;
use recede::scenario::Scenario;
use recede::sim::LoopSettings;
use std::time::Instant;

fn main() {
    let scenario = Scenario::builtin("seed").expect("built-in");
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let mut loop_times = Vec::new();
    let mut last = None;
    for _ in 0..reps {
        let mut noise = scenario.noise_source(0).expect("noise");
        let t = Instant::now();
        let out = run(&scenario, &mut noise, &LoopSettings::default()).expect("run");
        loop_times.push(t.elapsed().as_secs_f64());
        last = Some(out);
    }
    loop_times.sort_by(f64::total_cmp);
    let out = last.expect("at least one run");
    let s = &out.summary;
    println!(
        "steps {} reached {} | MPC median {:.1} us p90 {:.1} max {:.1} (iters median {}) | MHE median {:.1} us p90 {:.1} (iters {}) | loop median {:.2} ms",
        s.steps,
        s.reached_goal,
        s.mpc_time.median * 1e6,
        s.mpc_time.p90 * 1e6,
        s.mpc_time.max * 1e6,
        s.mpc_iterations.median,
        s.estimator_time.median * 1e6,
        s.estimator_time.p90 * 1e6,
        s.estimator_iterations.median,
        loop_times[loop_times.len() / 2] * 1e3
    );
}
