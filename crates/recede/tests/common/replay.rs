//! Closed-loop replay references (`reference/generate.py --closed-loop` for the seed,
//! `reference/cases_presets.py` for the other presets): the loader and the comparison of a
//! recede run with the IPOPT loop, shared by `closed_loop.rs` and `presets_reference.rs`.

use recede::estimator::Outcome;
use recede::sim::{LoopSettings, RunRecord};
use recede::solver::{SolveStatus, SolverSettings};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A recorded closed loop: ground truth and estimate at every step (`steps + 1` rows) and
/// the commanded controls (`steps` rows), with the noise file it was driven by.
#[derive(Debug, Deserialize)]
pub struct LoopReference {
    /// Initial ground truth and estimate.
    pub start: Vec<f64>,
    /// Steps taken.
    pub steps: usize,
    /// Ground truth, index 0..=steps.
    pub x_true: Vec<Vec<f64>>,
    /// Estimate, index 0..=steps.
    pub x_est: Vec<Vec<f64>>,
    /// Commanded controls, index 0..steps.
    pub u_cmd: Vec<Vec<f64>>,
    /// The noise CSV file, next to the JSON file.
    pub noise_file: String,
}

/// The folder of the reference fixtures.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/reference")
}

/// Reads a JSON fixture of any shape.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> T {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// IPOPT solved at 1e-12 and the loop amplifies solver error about 100-fold (the estimate
/// feeds the next plan), so the comparisons run both of recede's solvers at 1e-10.
pub fn tight_settings() -> LoopSettings {
    let tight = SolverSettings {
        tolerance: 1e-10,
        ..SolverSettings::default()
    };
    LoopSettings {
        mpc: tight.clone(),
        estimator: tight,
    }
}

/// Converged, or stopped at the round-off floor of the tolerance (`Acceptable`), as IPOPT's
/// side accepts its `Search_Direction_Becomes_Too_Small` at the floor: the trajectory
/// comparison is the test.
fn usable(status: Outcome) -> bool {
    matches!(
        status,
        Outcome::Solved(SolveStatus::Converged | SolveStatus::Acceptable)
    )
}

/// Asserts that `run` follows `reference` step by step to `tol` (truth, estimate and
/// commanded control) and that every MPC and estimator solve was usable without a
/// fallback (see [`usable`]). Returns the worst deviation. Angle states are compared as
/// they are, not modulo 2 pi: both loops keep their estimates continuous (the rule of
/// `recede::estimator::unwrap_angles`, followed by the reference scripts too), so an
/// estimate a full turn from IPOPT's is a failure.
pub fn assert_replay(name: &str, reference: &LoopReference, run: &RunRecord, tol: f64) -> f64 {
    let mut worst = 0.0_f64;
    let mut near = |what: &str, i: usize, ours: &[f64], theirs: &[f64]| {
        assert_eq!(
            ours.len(),
            theirs.len(),
            "{name}: {what} at step {i}: dimension"
        );
        for (j, (a, b)) in ours.iter().zip(theirs).enumerate() {
            let d = (a - b).abs();
            worst = worst.max(d);
            assert!(
                d < tol,
                "{name}: step {i} {what}[{j}]: {ours:?} vs IPOPT {theirs:?} (diff {d:e})"
            );
        }
    };
    for (i, s) in run.steps.iter().enumerate().take(reference.steps + 1) {
        if i == reference.steps {
            panic!("{name}: the run goes on after IPOPT's stopped at step {i}");
        }
        near("truth", i, &s.truth, &reference.x_true[i]);
        near("estimate", i, &s.estimate, &reference.x_est[i]);
        near("control", i, &s.control_commanded, &reference.u_cmd[i]);
        assert!(usable(s.mpc.status), "{name}: MPC at step {i}: {:?}", s.mpc);
        if let Some(e) = &s.estimator {
            assert!(usable(e.status), "{name}: estimator before step {i}: {e:?}");
            assert!(!e.fallback, "{name}: estimator before step {i}: {e:?}");
        }
        assert!(!s.mpc.fallback, "{name}: MPC at step {i}: {:?}", s.mpc);
    }
    assert_eq!(run.steps.len(), reference.steps, "{name}: number of steps");
    let n = reference.steps;
    near("final truth", n, &run.final_truth, &reference.x_true[n]);
    near(
        "final estimate",
        n,
        &run.final_estimate,
        &reference.x_est[n],
    );
    worst
}
