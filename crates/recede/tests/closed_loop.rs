//! The seed closed loop against CasADi + IPOPT: the same noise sequence (recorded by
//! `reference/generate.py --closed-loop`) must give the same trajectory to 1e-6.

#[path = "common/replay.rs"]
mod replay;

use recede::noise::{NoiseChannels, NoiseSource};
use recede::scenario::run;
use recede::scenario::Scenario;
use replay::{assert_replay, data_dir, read_json, tight_settings, LoopReference};

#[test]
fn seed_closed_loop_matches_ipopt() {
    let reference: LoopReference = read_json(&data_dir().join("closed_loop_seed.json"));
    let mut scenario = Scenario::builtin("seed").unwrap();
    scenario.start = reference.start.clone();
    scenario.validate().unwrap();
    let mut noise = NoiseSource::replay_file(
        data_dir().join(&reference.noise_file),
        &NoiseChannels::seed(),
    )
    .unwrap();
    let out = run(&scenario, &mut noise, &tight_settings()).unwrap();
    let worst = assert_replay("seed", &reference, &out, 1e-6);
    eprintln!(
        "closed loop: {} steps, worst deviation from IPOPT {worst:.1e}",
        out.steps.len()
    );
}
