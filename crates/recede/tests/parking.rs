//! A unicycle parks at the goal without creeping.
//!
//! A unicycle cannot move sideways. With stage costs alone and a 30-step horizon, the MPC
//! finds that for a lateral error of about 1 cm a manoeuvre costs more over its horizon than
//! standing still, so runs that arrive slightly off the goal's line creep towards it for
//! hundreds of steps (the `landmarks` preset without its terminal weight: 12 of 200 seeds
//! took 211-313 steps, against a median of 97; seeds 2, 5, 16 and 18 among the first 20).
//! The terminal weight (30 times the stage weight) removes that: every seed parks within a
//! few steps of the median. The `outliers` preset shares the landmarks task and had the same
//! trouble without its terminal weight (seeds 43, 58 and 183 of 200 took 234, 151 and 215
//! steps; seed 43 ended 0.25 m from the goal, its estimate pulled along by outliers while it
//! crept).

use recede::scenario::{run, Scenario};
use recede::sim::LoopSettings;

/// Runs `scenario` for seeds `0..seeds` and returns each run's step count, asserting that
/// every run reached the goal.
fn steps_to_goal(scenario: &Scenario, seeds: impl IntoIterator<Item = u64>) -> Vec<usize> {
    seeds
        .into_iter()
        .map(|seed| {
            let mut noise = scenario.noise_source(seed).unwrap();
            let out = run(scenario, &mut noise, &LoopSettings::default()).unwrap();
            assert!(
                out.summary.reached_goal,
                "{} seed {seed}: stopped {:.4} from the goal after {} steps",
                scenario.name, out.summary.final_estimate_distance, out.summary.steps
            );
            out.summary.steps
        })
        .collect()
}

/// The median is 96 steps; a run that creeps takes more than 200.
const PROMPT: usize = 120;

#[test]
fn landmarks_preset_parks_promptly() {
    let scenario = Scenario::builtin("landmarks").unwrap();
    let steps = steps_to_goal(&scenario, 0..20);
    let slow: Vec<(usize, usize)> = steps
        .iter()
        .copied()
        .enumerate()
        .filter(|&(_, n)| n > PROMPT)
        .collect();
    assert!(slow.is_empty(), "(seed, steps) over {PROMPT}: {slow:?}");
}

#[test]
fn without_the_terminal_weight_the_landmarks_robot_creeps() {
    // The same check fails without the terminal weight: what the test above guards is real.
    let mut scenario = Scenario::builtin("landmarks").unwrap();
    scenario.mpc.terminal_weight = vec![0.0; 3];
    scenario.validate().unwrap();
    let steps = steps_to_goal(&scenario, 0..20);
    let slow = steps.iter().filter(|&&n| n > PROMPT).count();
    assert!(slow >= 2, "steps per seed: {steps:?}");
}

/// The outliers preset's seeds that crept without the terminal weight.
const OUTLIER_CREEPERS: [u64; 3] = [43, 58, 183];

#[test]
fn outliers_preset_parks_promptly_on_the_seeds_that_crept() {
    let scenario = Scenario::builtin("outliers").unwrap();
    let steps = steps_to_goal(&scenario, OUTLIER_CREEPERS);
    assert!(steps.iter().all(|&n| n <= PROMPT), "steps: {steps:?}");
}

#[test]
fn without_the_terminal_weight_the_outliers_robot_creeps() {
    let mut scenario = Scenario::builtin("outliers").unwrap();
    scenario.mpc.terminal_weight = vec![0.0; 3];
    scenario.validate().unwrap();
    let steps = steps_to_goal(&scenario, OUTLIER_CREEPERS);
    let slow = steps.iter().filter(|&&n| n > PROMPT).count();
    assert!(slow >= 2, "steps per seed: {steps:?}");
}
