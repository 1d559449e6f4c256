//! Monte Carlo over seeds: the same result whatever the number of jobs, the files it
//! writes, the comparison of estimators, shards merged byte for byte like one run, the
//! bound hook, and (ignored, release) the 1000-seed check.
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
use recede_cli::montecarlo::{self, Folder, MonteCarloError, MonteCarloResult, Options};

const BOTH: [EstimatorKind; 2] = [EstimatorKind::Mhe, EstimatorKind::Ekf];

fn header(result: &MonteCarloResult) -> Vec<String> {
    montecarlo::csv_columns(&result.meta.states, false, true)
}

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
    let header = header(result);
    let first_time = header.iter().position(|h| h.ends_with("_s")).unwrap();
    montecarlo::runs_csv(result, true)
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
        result.runs.iter().find(|r| !r.outcome.finished())
    );
    assert_eq!(s.panics, 0);
    assert_eq!(s.non_finite_runs, 0);
    for r in &result.runs {
        let o = &r.outcome;
        assert_eq!(o.non_finite, 0, "seed {}", o.seed);
        let s = &o.summary;
        let mut numbers = vec![
            s.final_time,
            s.final_estimate_distance,
            s.final_truth_distance,
            o.final_estimation_error,
        ];
        numbers.extend(&s.rmse);
        assert_eq!(s.rmse.len(), result.meta.states.len());
        assert!(
            numbers.iter().all(|v| v.is_finite()),
            "seed {}: {o:?}",
            o.seed
        );
    }
    let json = montecarlo::summary_json(result, true).unwrap();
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
    assert!(one.runs[0].outcome.summary.rmse != one.runs[1].outcome.summary.rmse);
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
    assert!(s.final_truth_distance.median() < 0.2, "{s:?}");
    assert!(
        s.rmse[0].median() < 0.1 && s.rmse[1].median() < 0.1,
        "{s:?}"
    );
    assert_eq!(s.states, ["px", "py", "theta"]);
    let steps: usize = result.runs.iter().map(|r| r.outcome.summary.steps).sum();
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
    let written = montecarlo::write(&dir, &result, true).unwrap();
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
    assert_eq!(lines[0], header(&result).join(","));
    assert!(
        lines[0].contains(",rmse_px,rmse_py,rmse_theta,"),
        "{}",
        lines[0]
    );
    assert_eq!(lines.len(), 5);
    let columns = header(&result).len();
    for (line, seed) in lines[1..].iter().zip(0..) {
        assert_eq!(line.split(',').count(), columns, "{line}");
        assert!(line.starts_with(&format!("{seed},")), "{line}");
        assert!(line.ends_with(','), "no error text: {line}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["runs"], 4);
    assert_eq!(json["scenario"], "workshop");
    assert!(json["final_truth_distance"]["p90"].is_number());
    assert_eq!(json["states"][2], "theta");
    assert!(json.get("rmse_over_bound").is_none(), "no bound, no ratio");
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
fn compare_runs_each_estimator_on_the_same_seeds() {
    let scenario = workshop();
    let calls = AtomicUsize::new(0);
    let options = Options {
        jobs: 2,
        ..Options::default()
    };
    let cmp = montecarlo::compare(&scenario, &BOTH, 5..9, &options, |_| {
        calls.fetch_add(1, Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(calls.load(Ordering::Relaxed), 8);
    let (mhe, ekf) = (&cmp.results[0], &cmp.results[1]);
    assert_eq!(mhe.summary.estimator, "mhe");
    assert_eq!(ekf.summary.estimator, "ekf");
    assert_eq!(cmp.seeds_compared, 4);
    assert_healthy(mhe);
    assert_healthy(ekf);
    // On every seed and metric at most one estimator is strictly best.
    for metric in [
        cmp.wins
            .iter()
            .map(|w| w.final_truth_distance)
            .sum::<usize>(),
        cmp.wins.iter().map(|w| w.rmse[2]).sum::<usize>(),
    ] {
        assert!(metric <= 4, "{:?}", cmp.wins);
    }
    // The EKF is one closed-form update a step.
    assert!(ekf
        .runs
        .iter()
        .all(|r| r.outcome.summary.estimator_iterations.max == 0.0));
    // The same as a separate run with the estimator overridden.
    let alone = montecarlo::run(
        &montecarlo::with_estimator(&scenario, EstimatorKind::Ekf),
        5..9,
        1,
        |_| {},
    )
    .unwrap();
    assert_eq!(alone.outcomes(), ekf.outcomes());
    // The list is taken in the order given.
    let reversed =
        montecarlo::compare(&scenario, &[EstimatorKind::Ekf], 5..9, &options, |_| {}).unwrap();
    assert_eq!(reversed.results[0].outcomes(), ekf.outcomes());
    let table = montecarlo::format_comparison(&cmp);
    assert!(table.contains("MHE vs EKF"), "{table}");
    assert!(table.contains("RMSE theta"), "{table}");
    let dir = scratch_dir("compare");
    montecarlo::write_comparison(&dir, &cmp, true).unwrap();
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
    assert_eq!(json["seeds_compared"], 4);
    assert_eq!(json["estimators"][1], "ekf");
    assert_eq!(json["summaries"][1]["estimator"], "ekf");
    std::fs::remove_dir_all(&dir).unwrap();
    let err = montecarlo::compare(&scenario, &[EstimatorKind::Mhe; 2], 5..9, &options, |_| {
        panic!("nothing may run")
    })
    .unwrap_err();
    assert!(matches!(err, MonteCarloError::Estimators(_)), "{err}");
}

/// The bytes of every file under `dir`, by path relative to it.
fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn two_shards_of_three_seeds_merge_into_one_run_of_six_byte_for_byte() {
    let scenario = workshop();
    let dir = scratch_dir("shards");
    let whole = montecarlo::run(&scenario, 0..6, 2, |_| {}).unwrap();
    montecarlo::write(&dir.join("whole"), &whole, false).unwrap();
    // Shards written in either order; merged from the folders alone.
    for (name, seeds) in [("b", 3..6), ("a", 0..3)] {
        let shard = montecarlo::run(&scenario, seeds, 1, |_| {}).unwrap();
        montecarlo::write(&dir.join(name), &shard, false).unwrap();
    }
    let (merged, timed) = montecarlo::merge_folders(&[dir.join("b"), dir.join("a")]).unwrap();
    assert!(!timed);
    let Folder::Single(merged) = merged else {
        panic!("a single estimator's shards")
    };
    assert_eq!(merged.outcomes(), whole.outcomes());
    assert_eq!(merged.summary, whole.summary);
    montecarlo::write(&dir.join("merged"), &merged, false).unwrap();
    let (a, b) = (files(&dir.join("whole")), files(&dir.join("merged")));
    assert_eq!(a.len(), 4);
    for ((name_a, bytes_a), (name_b, bytes_b)) in a.iter().zip(&b) {
        assert_eq!(name_a, name_b);
        assert!(bytes_a == bytes_b, "{name_a} differs");
    }
    // Comparisons merge too, estimator by estimator.
    let options = Options {
        jobs: 2,
        ..Options::default()
    };
    let whole = montecarlo::compare(&scenario, &BOTH, 0..4, &options, |_| {}).unwrap();
    montecarlo::write_comparison(&dir.join("cmp-whole"), &whole, false).unwrap();
    for (name, seeds) in [("c1", 0..1), ("c2", 1..4)] {
        let shard = montecarlo::compare(&scenario, &BOTH, seeds, &options, |_| {}).unwrap();
        montecarlo::write_comparison(&dir.join(name), &shard, false).unwrap();
    }
    let (merged, _) = montecarlo::merge_folders(&[dir.join("c1"), dir.join("c2")]).unwrap();
    let Folder::Comparison(merged) = merged else {
        panic!("comparison shards")
    };
    montecarlo::write_comparison(&dir.join("cmp-merged"), &merged, false).unwrap();
    assert_eq!(
        files(&dir.join("cmp-whole")),
        files(&dir.join("cmp-merged"))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn shards_that_do_not_belong_together_are_refused_by_name() {
    let scenario = workshop();
    let dir = scratch_dir("mismatch");
    let write = |name: &str, scenario: &Scenario, seeds: std::ops::Range<u64>| {
        let r = montecarlo::run(scenario, seeds, 1, |_| {}).unwrap();
        montecarlo::write(&dir.join(name), &r, true).unwrap();
        dir.join(name)
    };
    let a = write("a", &scenario, 0..2);
    let overlap = write("overlap", &scenario, 1..3);
    let gap = write("gap", &scenario, 3..4);
    let ekf = write(
        "ekf",
        &montecarlo::with_estimator(&scenario, EstimatorKind::Ekf),
        2..3,
    );
    let mut other = scenario.clone();
    other.mpc.horizon += 1;
    let other = write("other", &other, 2..3);
    for (shards, words) in [
        (vec![a.clone(), overlap], vec!["overlap", "seeds 0..=1"]),
        (vec![gap, a.clone()], vec!["seeds 2..=2 are missing"]),
        (vec![a.clone(), ekf], vec!["estimator mhe", "estimator ekf"]),
        (
            vec![a.clone(), other],
            vec!["not shards of one sweep", "digest"],
        ),
    ] {
        let err = montecarlo::merge_folders(&shards).unwrap_err().to_string();
        for w in words {
            assert!(err.contains(w), "{w:?} not in {err}");
        }
        assert!(
            err.contains(&*a.to_string_lossy()),
            "names the folder: {err}"
        );
    }
    // Timed shards merge, with their wall-clock columns.
    let rest = write("rest", &scenario, 2..4);
    let (merged, timed) = montecarlo::merge_folders(&[a, rest]).unwrap();
    assert!(timed);
    let Folder::Single(merged) = merged else {
        panic!("single")
    };
    assert_eq!(merged.summary.runs, 4);
    assert!(merged.timing.mpc_time.solves > 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bound_gives_rmse_over_bound_columns_and_statistics() {
    let scenario = workshop();
    // A stand-in bound (the posterior Cramer-Rao bound plugs in here): half the run's own
    // RMSE of each state, so that every ratio is exactly 2.
    let bound = |_: &Scenario, record: &recede::sim::RunRecord| {
        Some(record.summary.rmse.iter().map(|r| r / 2.0).collect())
    };
    let options = Options {
        jobs: 2,
        bound: Some(&bound),
    };
    let result = montecarlo::run_with(&scenario, 0..3, &options, |_| {}).unwrap();
    let ratios = result.summary.rmse_over_bound.as_ref().expect("ratios");
    assert_eq!(ratios.len(), 3);
    for r in ratios {
        assert_eq!((r.count, r.mean, r.percentiles.max), (3, 2.0, 2.0));
    }
    let csv = montecarlo::runs_csv(&result, false);
    assert!(
        csv.lines().next().unwrap().contains(",bound_rmse_theta,"),
        "{csv}"
    );
    let squares = result
        .summary
        .squared_rmse_over_bound
        .as_ref()
        .expect("squares");
    for r in squares {
        assert_eq!((r.count, r.mean, r.percentiles.max), (3, 4.0, 4.0));
    }
    let table = montecarlo::format_table(&result);
    assert!(table.contains("RMSE / bound theta"), "{table}");
    assert!(table.contains("(RMSE / bound)^2 theta"), "{table}");
    // Read back, the bound is kept.
    let dir = scratch_dir("bound");
    montecarlo::write(&dir, &result, false).unwrap();
    let (back, _) = montecarlo::read_single(&dir).unwrap();
    assert_eq!(back.outcomes(), result.outcomes());
    assert_eq!(back.summary, result.summary);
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
    let err = montecarlo::compare(&scenario, &BOTH, 0..2, &Options::default(), |_| {
        panic!("nothing may run")
    })
    .unwrap_err();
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
    montecarlo::write(&dir, &result, true).unwrap();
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
                let options = Options {
                    jobs: 2,
                    ..Options::default()
                };
                let cmp = montecarlo::compare(&scenario, &BOTH, 0..200, &options, |_| {}).unwrap();
                println!("### {name}, start-up {startup:?}, MHE weighting {weighting:?}");
                print!("{}", montecarlo::format_comparison(&cmp));
                cmp.results.iter().for_each(assert_healthy);
                let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
                    .join(format!("compare-{name}-{startup:?}-{weighting:?}-200").to_lowercase());
                montecarlo::write_comparison(&dir, &cmp, true).unwrap();
                println!("files in {}", dir.display());
            }
        }
    }
}

/// `recede` in `cwd` with `args`.
fn recede(cwd: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_recede"))
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_command_line_shards_merges_and_compares_any_list() {
    let cwd = scratch_dir("cli");
    std::fs::create_dir_all(&cwd).unwrap();
    let run = |args: &[&str]| {
        let mut all = vec!["montecarlo", "-s", "workshop", "--no-timing", "-j", "1"];
        all.extend(args);
        recede(&cwd, &all)
    };
    for (args, code) in [
        (&["-n", "2", "-o", "a"][..], 0),
        (&["--first-seed", "2", "-n", "2", "-o", "b"], 0),
        (&["--seed", "1", "-n", "2", "-o", "overlap"], 0),
        (&["-n", "4", "-o", "whole"], 0),
    ] {
        let out = run(args);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {out:?}");
    }
    let merged = recede(&cwd, &["montecarlo", "merge", "b", "a", "--out", "merged"]);
    assert_eq!(merged.status.code(), Some(0), "{merged:?}");
    for f in ["runs.csv", "summary.json", "distributions.svg"] {
        let a = std::fs::read(cwd.join("whole").join(f)).unwrap();
        let b = std::fs::read(cwd.join("merged").join(f)).unwrap();
        assert!(a == b, "{f} differs");
    }
    let bad = recede(&cwd, &["montecarlo", "merge", "a", "overlap", "-o", "m2"]);
    assert_eq!(bad.status.code(), Some(2), "{bad:?}");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("overlap") && err.contains("a (seeds 0..=1)"),
        "{err}"
    );
    assert!(!cwd.join("m2").exists());
    let cmp = run(&["--compare", "ekf", "-n", "2", "-o", "cmp"]);
    assert_eq!(cmp.status.code(), Some(0), "{cmp:?}");
    assert!(cwd.join("cmp/ekf/runs.csv").is_file() && !cwd.join("cmp/mhe").exists());
    let twice = run(&["--compare", "mhe,mhe", "-n", "2", "-o", "cmp2"]);
    assert_eq!(twice.status.code(), Some(2), "{twice:?}");
    assert!(String::from_utf8_lossy(&twice.stderr).contains("mhe is listed twice"));
    std::fs::remove_dir_all(&cwd).unwrap();
}
