//! Monte Carlo over seeds: the same result whatever the number of jobs, the files it
//! writes, the MHE-vs-EKF comparison, and (ignored, release) the 1000-seed check.
//!
//! The normal suite runs the `workshop` scenario (short: 100 steps at most, N = 10) with
//! the growing start-up, which a debug build runs in about half a second a seed with the
//! MHE (its seed start-up loses the heading at the goal on most seeds and then runs the
//! full 100 steps, see the README), and its 50-seed check with the EKF (a tenth of that). The 1000-seed check of the `seed`
//! scenario and the MHE-vs-EKF numbers are `#[ignore]`d; run them in release:
//!
//! ```text
//! cargo test --release -p recede-cli --test montecarlo -- --ignored --nocapture
//! ```

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use recede::scenario::{EstimatorKind, Scenario, Startup, Weighting};
use recede_cli::montecarlo::{self, MonteCarloError, MonteCarloResult, CSV_HEADER};

/// The workshop scenario with the growing start-up (quick in a debug build).
fn workshop() -> Scenario {
    let mut s = Scenario::builtin("workshop").unwrap();
    s.estimator.startup = Startup::Growing;
    s
}

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recede-mc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The reproducible columns of `runs.csv` (everything before the wall-clock ones), and the
/// error column.
fn reproducible_csv(result: &MonteCarloResult) -> Vec<String> {
    let header: Vec<&str> = CSV_HEADER.split(',').collect();
    let first_time = header.iter().position(|h| h.ends_with("_s")).unwrap();
    montecarlo::runs_csv(result)
        .lines()
        .map(|line| {
            let fields: Vec<&str> = line.splitn(header.len(), ',').collect();
            format!(
                "{}|{}",
                fields[..first_time].join(","),
                fields[header.len() - 1]
            )
        })
        .collect()
}

fn assert_healthy(result: &MonteCarloResult) {
    let s = &result.summary;
    assert_eq!(
        s.errors,
        0,
        "{:?}",
        result.runs.iter().find(|r| r.outcome.error.is_some())
    );
    assert_eq!(s.panics, 0);
    assert_eq!(s.non_finite_runs, 0);
    for r in &result.runs {
        let o = &r.outcome;
        assert_eq!(o.non_finite, 0, "seed {}", o.seed);
        let numbers = [
            o.final_time,
            o.final_estimate_distance,
            o.final_truth_distance,
            o.final_estimation_error,
            o.rmse[0],
            o.rmse[1],
            o.rmse[2],
        ];
        assert!(
            numbers.iter().all(|v| v.is_finite()),
            "seed {}: {o:?}",
            o.seed
        );
    }
    let json = montecarlo::summary_json(result).unwrap();
    assert!(
        !json.contains("NaN") && !json.contains("null") && !json.contains("inf"),
        "{json}"
    );
}

#[test]
fn the_result_is_the_same_whatever_the_number_of_jobs() {
    let scenario = workshop();
    let one = montecarlo::run(&scenario, 10..14, 1, |_| {}).unwrap();
    let two = montecarlo::run(&scenario, 10..14, 2, |_| {}).unwrap();
    let three = montecarlo::run(&scenario, 10..14, 3, |_| {}).unwrap();
    assert_eq!(one.timing.jobs, 1);
    assert_eq!(two.timing.jobs, 2);
    for other in [&two, &three] {
        assert_eq!(one.outcomes(), other.outcomes());
        assert_eq!(one.summary, other.summary);
        assert_eq!(reproducible_csv(&one), reproducible_csv(other));
        let (png_a, svg_a) = montecarlo::render_figure(&[&one]).unwrap();
        let (png_b, svg_b) = montecarlo::render_figure(&[other]).unwrap();
        assert!(png_a == png_b && svg_a == svg_b, "the figure differs");
    }
    let seeds: Vec<u64> = one.runs.iter().map(|r| r.outcome.seed).collect();
    assert_eq!(seeds, (10..14).collect::<Vec<_>>());
    // The seeds differ from each other.
    assert!(one.runs[0].outcome.rmse != one.runs[1].outcome.rmse);
}

#[test]
fn fifty_seeds_of_the_workshop_scenario_with_the_ekf() {
    let scenario =
        montecarlo::with_estimator(&Scenario::builtin("workshop").unwrap(), EstimatorKind::Ekf);
    let calls = AtomicUsize::new(0);
    let seen = Mutex::new(Vec::new());
    let result = montecarlo::run(&scenario, 0..50, 2, |done| {
        calls.fetch_add(1, Ordering::Relaxed);
        seen.lock().unwrap().push(done);
    })
    .unwrap();
    assert_eq!(calls.load(Ordering::Relaxed), 50);
    let mut seen = seen.into_inner().unwrap();
    seen.sort_unstable();
    assert_eq!(seen, (1..=50).collect::<Vec<_>>());
    assert_healthy(&result);
    let s = &result.summary;
    assert_eq!((s.runs, s.first_seed, s.estimator.as_str()), (50, 0, "ekf"));
    assert!(s.success_rate >= 0.9, "{s:?}");
    assert!(s.final_truth_distance.median < 0.2, "{s:?}");
    assert!(s.rmse[0].median < 0.1 && s.rmse[1].median < 0.1, "{s:?}");
    let steps: usize = result.runs.iter().map(|r| r.outcome.steps).sum();
    assert_eq!(result.timing.mpc_time.solves, steps);
    let table = montecarlo::format_table(&result);
    println!("{table}");
    assert!(table.contains("reached the goal:"), "{table}");
    assert!(table.contains("RMSE theta"), "{table}");
}

#[test]
fn write_makes_the_csv_the_summary_and_the_figure() {
    let scenario = workshop();
    let result = montecarlo::run(&scenario, 0..4, 2, |_| {}).unwrap();
    let dir = scratch_dir("write");
    let written = montecarlo::write(&dir, &result).unwrap();
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "runs.csv",
            "distributions.png",
            "distributions.svg",
            "summary.json"
        ]
    );
    let mut listed: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    listed.sort();
    assert_eq!(
        listed,
        [
            "distributions.png",
            "distributions.svg",
            "runs.csv",
            "summary.json"
        ],
        "no partial file left"
    );
    let csv = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], CSV_HEADER);
    assert_eq!(lines.len(), 5);
    let columns = CSV_HEADER.split(',').count();
    for (line, seed) in lines[1..].iter().zip(0..) {
        assert_eq!(line.split(',').count(), columns, "{line}");
        assert!(line.starts_with(&format!("{seed},")), "{line}");
        assert!(line.ends_with(','), "no error text: {line}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["runs"], 4);
    assert_eq!(json["scenario"], "workshop");
    assert!(json["final_truth_distance"]["p95"].is_number());
    assert!(json["rmse"][2]["median"].is_number());
    assert!(json["timing"]["mpc_time"]["p99"].is_number());
    assert_eq!(json["timing"]["jobs"], 2);
    let png = std::fs::read(dir.join("distributions.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(dir.join("distributions.svg")).unwrap();
    roxmltree::Document::parse(&svg).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compare_runs_the_mhe_and_the_ekf_on_the_same_seeds() {
    let scenario = workshop();
    let calls = AtomicUsize::new(0);
    let cmp = montecarlo::compare(&scenario, 5..9, 2, |_| {
        calls.fetch_add(1, Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(calls.load(Ordering::Relaxed), 8);
    assert_eq!(cmp.mhe.summary.estimator, "mhe");
    assert_eq!(cmp.ekf.summary.estimator, "ekf");
    assert_eq!(cmp.ekf.scenario.estimator.kind, EstimatorKind::Ekf);
    assert_eq!(cmp.paired.seeds, 4);
    assert_healthy(&cmp.mhe);
    assert_healthy(&cmp.ekf);
    // The EKF is one closed-form update a step.
    assert!(cmp
        .ekf
        .runs
        .iter()
        .all(|r| r.outcome.estimator_iterations.max == 0.0));
    // The same as two separate runs with the estimator overridden.
    let ekf = montecarlo::run(
        &montecarlo::with_estimator(&scenario, EstimatorKind::Ekf),
        5..9,
        1,
        |_| {},
    )
    .unwrap();
    assert_eq!(ekf.outcomes(), cmp.ekf.outcomes());
    let table = montecarlo::format_comparison(&cmp);
    assert!(table.contains("MHE vs EKF"), "{table}");
    let dir = scratch_dir("compare");
    montecarlo::write_comparison(&dir, &cmp).unwrap();
    for f in [
        "comparison.json",
        "distributions.png",
        "distributions.svg",
        "mhe/runs.csv",
        "mhe/summary.json",
        "ekf/runs.csv",
        "ekf/summary.json",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("comparison.json")).unwrap())
            .unwrap();
    assert_eq!(json["paired"]["seeds"], 4);
    assert_eq!(json["ekf"]["estimator"], "ekf");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_an_error_before_anything_runs() {
    let mut scenario = Scenario::builtin("workshop").unwrap();
    let err = montecarlo::run(&scenario, 3..3, 1, |_| {}).unwrap_err();
    assert!(matches!(err, MonteCarloError::NoRuns), "{err}");
    scenario.mpc.horizon = 0;
    let err = montecarlo::run(&scenario, 0..2, 1, |_| panic!("nothing may run")).unwrap_err();
    assert_eq!(err.to_string(), "mpc.horizon: must be at least 1, got 0");
    let err = montecarlo::compare(&scenario, 0..2, 1, |_| panic!("nothing may run")).unwrap_err();
    assert!(matches!(err, MonteCarloError::Scenario(_)), "{err}");
    assert_eq!(montecarlo::seeds(u64::MAX - 1, 5), u64::MAX - 1..u64::MAX);
    let scenario = Scenario::builtin("workshop").unwrap();
    let err = montecarlo::run(&scenario, montecarlo::seeds(0, u64::MAX), 1, |_| {
        panic!("nothing may run")
    })
    .unwrap_err();
    assert!(matches!(err, MonteCarloError::TooManyRuns { .. }), "{err}");
    assert_eq!(montecarlo::parse_estimator("ekf"), Ok(EstimatorKind::Ekf));
}

/// 1000 seeds of the seed scenario, 2 jobs: no panic, no error, no non-finite number.
/// Release only: `cargo test --release -p recede-cli --test montecarlo -- --ignored`.
#[test]
#[ignore = "release-build check: 1000 seeds of the seed scenario"]
fn a_thousand_seeds_of_the_seed_scenario() {
    let scenario = Scenario::builtin("seed").unwrap();
    let result = montecarlo::run(&scenario, 0..1000, 2, |_| {}).unwrap();
    print!("{}", montecarlo::format_table(&result));
    assert_healthy(&result);
    assert_eq!(result.summary.runs, 1000);
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("montecarlo-seed-1000");
    montecarlo::write(&dir, &result).unwrap();
    println!("files in {}", dir.display());
}

/// MHE vs EKF on 200 seeds of `seed` and `workshop`, each with both start-ups and both MHE
/// weightings set explicitly (the numbers for the README; the EKF ignores the weighting).
#[test]
#[ignore = "release-build report: MHE vs EKF on 200 seeds"]
fn mhe_versus_ekf_on_200_seeds() {
    for name in ["seed", "workshop"] {
        for startup in [Startup::Seed, Startup::Growing] {
            for weighting in [Weighting::InverseStd, Weighting::InverseCovariance] {
                let mut scenario = Scenario::builtin(name).unwrap();
                scenario.estimator.startup = startup;
                scenario.estimator.weighting = weighting;
                let cmp = montecarlo::compare(&scenario, 0..200, 2, |_| {}).unwrap();
                println!("### {name}, start-up {startup:?}, MHE weighting {weighting:?}");
                print!("{}", montecarlo::format_comparison(&cmp));
                assert_healthy(&cmp.mhe);
                assert_healthy(&cmp.ekf);
                let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
                    .join(format!("compare-{name}-{startup:?}-{weighting:?}-200").to_lowercase());
                montecarlo::write_comparison(&dir, &cmp).unwrap();
                println!("files in {}", dir.display());
            }
        }
    }
}
