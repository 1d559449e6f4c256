//! The estimation limit in `recede montecarlo`: on by default, each estimator's RMSE /
//! bound per state in the table, `runs.csv` and `summary.json`, also under `--compare`;
//! shards with the bound still merge byte for byte like one run (`--no-timing`); and
//! `--no-bound` leaves it out.

mod cli_support;

use std::fs;

use cli_support::{fresh_dir, recede, success};

fn summary(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

/// The ratios and bounds of a summary: one entry per state, each with a finite mean.
fn check_ratios(json: &serde_json::Value, runs: u64) {
    for key in ["rmse_over_bound", "squared_rmse_over_bound", "bound_rmse"] {
        let stats = json[key]
            .as_array()
            .unwrap_or_else(|| panic!("{key}: {json}"));
        assert_eq!(stats.len(), 3, "{key}: px, py, theta");
        for s in stats {
            assert_eq!(s["count"], runs, "{key}: {s}");
            let mean = s["mean"].as_f64().unwrap();
            assert!(mean.is_finite() && mean > 0.0, "{key}: {s}");
        }
    }
    // Each ratio is the run's RMSE over its bound: the bound is below the RMSE for these
    // estimators on average, so the ratios are not tiny.
    for s in json["rmse_over_bound"].as_array().unwrap() {
        assert!(s["mean"].as_f64().unwrap() > 0.5, "{s}");
    }
    // The mean of the squares is at least the square of the mean (Jensen).
    let means = |key: &str| -> Vec<f64> {
        json[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["mean"].as_f64().unwrap())
            .collect()
    };
    for (r, r2) in means("rmse_over_bound")
        .iter()
        .zip(means("squared_rmse_over_bound"))
    {
        assert!(r2 >= r * r * (1.0 - 1e-12), "{r}^2 > {r2}");
    }
}

#[test]
fn the_bound_is_in_the_table_the_files_and_every_estimator_of_a_comparison() {
    let cwd = fresh_dir("mc-bound-compare");
    let out = success(&recede(
        &cwd,
        &[
            "montecarlo",
            "-s",
            "workshop",
            "-n",
            "3",
            "--compare",
            "--no-timing",
            "--out",
            "cmp",
        ],
    ));
    assert!(out.contains("RMSE / bound theta"), "{out}");
    assert!(out.contains("bound on RMSE px"), "{out}");
    for estimator in ["mhe", "ekf"] {
        let dir = cwd.join("cmp").join(estimator);
        check_ratios(&summary(&dir.join("summary.json")), 3);
        let csv = fs::read_to_string(dir.join("runs.csv")).unwrap();
        let header = csv.lines().next().unwrap();
        assert!(
            header.contains(",bound_rmse_px,bound_rmse_py,bound_rmse_theta,"),
            "{header}"
        );
        let svg = fs::read_to_string(dir.join("distributions.svg")).unwrap();
        assert!(svg.contains("RMSE / bound px"), "a figure panel per state");
    }
}

#[test]
fn shards_with_the_bound_merge_byte_for_byte_and_no_bound_leaves_it_out() {
    let cwd = fresh_dir("mc-bound-merge");
    let run = |args: &[&str]| {
        let mut all = vec!["montecarlo", "-s", "workshop", "--no-timing"];
        all.extend_from_slice(args);
        success(&recede(&cwd, &all));
    };
    run(&["-n", "4", "--out", "whole"]);
    run(&["-n", "2", "--out", "a"]);
    run(&["-n", "2", "--first-seed", "2", "--out", "b"]);
    success(&recede(
        &cwd,
        &[
            "montecarlo",
            "merge",
            "b",
            "a",
            "--no-timing",
            "--out",
            "merged",
        ],
    ));
    for file in ["runs.csv", "summary.json", "distributions.svg"] {
        assert_eq!(
            fs::read(cwd.join("whole").join(file)).unwrap(),
            fs::read(cwd.join("merged").join(file)).unwrap(),
            "{file}"
        );
    }
    check_ratios(&summary(&cwd.join("merged/summary.json")), 4);

    run(&["-n", "2", "--no-bound", "--out", "plain"]);
    let json = summary(&cwd.join("plain/summary.json"));
    assert!(json.get("rmse_over_bound").is_none(), "{json}");
    assert!(json.get("squared_rmse_over_bound").is_none(), "{json}");
    assert!(json.get("bound_rmse").is_none(), "{json}");
    let csv = fs::read_to_string(cwd.join("plain/runs.csv")).unwrap();
    assert!(!csv.contains("bound_rmse_"), "{csv}");
}
