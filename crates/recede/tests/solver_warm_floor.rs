//! Warm starts at the barrier floor. In the `dynamic` preset's closed loop (replayed with
//! the reference noise, both solvers at 1e-10 as in `presets_reference.rs`) the warm MHE of
//! step 40 starts with its newest control 1.8e-9 inside a weakly active bound (multiplier
//! about 7e-5 at the solution). When the barrier reached its floor the remaining Newton
//! steps changed the barrier objective (about 53) by less than its round-off, the filter
//! backtracked on noise, the primal step was cut while the multipliers took their full
//! step, and the solve stalled at a stationarity error of 1e-5 after 22 iterations (the
//! estimator then retried cold, 14 more). Every warm MHE solve of the loop must now
//! converge on its own, in a handful of iterations.
//!
//! The preset's MHE has since left its controls unbounded (the applied control is the
//! command plus actuator noise, which leaves the MPC's box), so this test puts the MPC's
//! control bounds back on it: the loop is then the one described above, with the same
//! start and noise, and the near-active bound is still exercised.

#[path = "common/replay.rs"]
#[allow(dead_code)]
mod replay;

use recede::estimator::Outcome;
use recede::noise::NoiseSource;
use recede::scenario::{build, run, Scenario};
use recede::solver::SolveStatus;
use replay::{data_dir, read_json, tight_settings, LoopReference};

#[test]
fn the_dynamic_presets_warm_mhe_converges_at_the_barrier_floor() {
    let path = data_dir().join("presets/dynamic.json");
    let reference: LoopReference = read_json(&path);
    let mut scenario = Scenario::builtin("dynamic").unwrap();
    scenario.start = reference.start.clone();
    scenario.estimator.control_lower = scenario.mpc.control_lower.clone();
    scenario.estimator.control_upper = scenario.mpc.control_upper.clone();
    let settings = tight_settings();
    let channels = build(&scenario, &settings).unwrap().noise_channels();
    let noise_path = data_dir().join("presets").join(&reference.noise_file);
    let mut noise = NoiseSource::replay_file(noise_path, &channels).unwrap();
    let out = run(&scenario, &mut noise, &settings).unwrap();
    let mut solves = 0;
    for step in &out.steps {
        let Some(est) = &step.estimator else { continue };
        solves += 1;
        assert!(
            matches!(
                est.status,
                Outcome::Solved(SolveStatus::Converged | SolveStatus::Acceptable)
            ) && !est.fallback,
            "step {}: {est:?}",
            step.step
        );
        // The first solve is cold. The stalled warm one took 22 iterations (36 with the
        // cold retry); the others at most 12.
        assert!(
            solves == 1 || est.iterations <= 15,
            "step {}: {est:?}",
            step.step
        );
    }
    assert!(solves > 50, "{solves} estimator solves");
}
