//! The seed closed loop against CasADi + IPOPT: the same noise sequence (recorded by
//! `reference/generate.py --closed-loop`) must give the same trajectory to 1e-6.

use recede::estimator::Outcome;
use recede::noise::{NoiseChannels, NoiseSource};
use recede::scenario::run;
use recede::scenario::Scenario;
use recede::sim::LoopSettings;
use recede::solver::SolveStatus;
use recede::solver::SolverSettings;
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Deserialize)]
struct Reference {
    start: [f64; 3],
    steps: usize,
    x_true: Vec<[f64; 3]>,
    x_est: Vec<[f64; 3]>,
    u_cmd: Vec<[f64; 2]>,
    noise_file: String,
}

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/reference")
        .join(name)
}

#[test]
fn seed_closed_loop_matches_ipopt() {
    let reference: Reference =
        serde_json::from_str(&std::fs::read_to_string(data("closed_loop_seed.json")).unwrap())
            .unwrap();
    let mut scenario = Scenario::builtin("seed").unwrap();
    scenario.start = reference.start.to_vec();
    scenario.validate().unwrap();
    let mut noise =
        NoiseSource::replay_file(data(&reference.noise_file), &NoiseChannels::seed()).unwrap();
    // IPOPT solved at 1e-12 and the loop amplifies solver error about 100-fold (the
    // estimate feeds the next plan), so the comparison runs both solvers at 1e-10.
    let tight = SolverSettings {
        tolerance: 1e-10,
        ..SolverSettings::default()
    };
    let settings = LoopSettings {
        mpc: tight.clone(),
        estimator: tight,
    };
    let out = run(&scenario, &mut noise, &settings).unwrap();
    assert_eq!(out.steps.len(), reference.steps, "number of steps");
    let mut worst = 0.0_f64;
    for (i, s) in out.steps.iter().enumerate() {
        for j in 0..3 {
            let d = (s.truth[j] - reference.x_true[i][j])
                .abs()
                .max((s.estimate[j] - reference.x_est[i][j]).abs());
            worst = worst.max(d);
            assert!(
                d < 1e-6,
                "step {i} state {j}: truth {:?} vs {:?}, estimate {:?} vs {:?}",
                s.truth,
                reference.x_true[i],
                s.estimate,
                reference.x_est[i]
            );
        }
        for j in 0..2 {
            let d = (s.control_commanded[j] - reference.u_cmd[i][j]).abs();
            worst = worst.max(d);
            assert!(
                d < 1e-6,
                "step {i} control {j}: {:?} vs {:?}",
                s.control_commanded,
                reference.u_cmd[i]
            );
        }
        assert_eq!(
            s.mpc.status,
            Outcome::Solved(SolveStatus::Converged),
            "step {i}"
        );
        if let Some(e) = &s.estimator {
            assert_eq!(
                e.status,
                Outcome::Solved(SolveStatus::Converged),
                "step {i}"
            );
        }
    }
    for j in 0..3 {
        assert!((out.final_truth[j] - reference.x_true[reference.steps][j]).abs() < 1e-6);
        assert!((out.final_estimate[j] - reference.x_est[reference.steps][j]).abs() < 1e-6);
    }
    eprintln!(
        "closed loop: {} steps, worst deviation from IPOPT {worst:.1e}",
        out.steps.len()
    );
}
