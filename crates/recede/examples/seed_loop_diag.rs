use recede::scenario::Scenario;
use recede::sim::closed_loop::build_mpc;
use recede::sim::{run, LoopSettings};
use std::time::Instant;
fn main() {
    let scenario = Scenario::builtin("seed").unwrap();
    let mut noise = scenario.noise_source(0).unwrap();
    let out = run(&scenario, &mut noise, &LoopSettings::default()).unwrap();
    let mut mpc = build_mpc(&scenario, Default::default()).unwrap();
    let mut total_it = 0;
    let t = Instant::now();
    for s in out.steps.iter() {
        let o = mpc.step(s.estimate);
        total_it += o.info.iterations;
    }
    let el = t.elapsed();
    println!(
        "{} steps, {} iterations, {:?} total, {:?} per iteration",
        out.steps.len(),
        total_it,
        el,
        el / total_it as u32
    );
}
