//! The `outliers` preset and the scenario fields of the robust MHE through the CLI: a run
//! with outliers replays exactly from its noise file, and bad `huber`, `arrival` and
//! outlier fields are refused by `check`, `run` and `montecarlo` alike (exit 2, the field
//! named, nothing left behind).

mod cli_support;

use std::fs;

use cli_support::*;

#[test]
fn an_outlier_run_replays_exactly_from_its_noise_file() {
    let cwd = fresh_dir("outliers_replay");
    let run = |extra: &[&str], out: &str| {
        let mut args = vec!["run", "--scenario", "outliers", "--no-plots", "--no-timing"];
        args.extend(extra);
        args.extend(["--out", out]);
        success(&recede(&cwd, &args));
        cwd.join(out)
    };
    let original = run(&["--seed", "3"], "live");
    let noise = fs::read_to_string(original.join("noise.csv")).unwrap();
    // The outliers are in the recorded noise: some range noise is far beyond its 1 mm std.
    let big = noise
        .lines()
        .skip(1)
        .filter(|l| {
            let dr: f64 = l.split(',').nth(3).unwrap().parse().unwrap();
            dr.abs() > 0.01
        })
        .count();
    assert!(big > 0, "no outlier in\n{noise}");
    let file = original.join("noise.csv");
    let replay = run(&["--noise", file.to_str().unwrap()], "replay");
    for f in ["steps.csv", "noise.csv"] {
        assert_eq!(
            fs::read(original.join(f)).unwrap(),
            fs::read(replay.join(f)).unwrap(),
            "{f}"
        );
    }
    assert_eq!(
        summary(&original)["final_truth"],
        summary(&replay)["final_truth"]
    );
}

#[test]
fn bad_robust_fields_are_refused_by_every_command() {
    let preset = recede::scenario::builtin_toml("outliers").unwrap();
    for (from, to, expected) in [
        (
            "huber = [3.0, 3.0, 3.0, 3.0, 3.0, 3.0]",
            "huber = [3.0]",
            "estimator.huber: has 1 entries",
        ),
        (
            "huber = [3.0, 3.0, 3.0, 3.0, 3.0, 3.0]",
            "huber = [3.0, -2.0, 3, 3, 3, 3]",
            "estimator.huber[1]: must be positive",
        ),
        (
            "arrival = \"kalman\"",
            "arrival = \"smoothed\"",
            "estimator.arrival",
        ),
        (
            "outlier_probability = [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]",
            "outlier_probability = [0.05, 2.0, 0, 0, 0, 0]",
            "noise.outlier_probability[1]: must be in [0, 1], got 2",
        ),
    ] {
        let cwd = fresh_dir("outliers_bad");
        let file = cwd.join("bad.toml");
        fs::write(&file, preset.replacen(from, to, 1)).unwrap();
        refused_by_every_command(&cwd, &file, expected);
    }
}

#[test]
fn the_documented_scenario_variants_are_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/scenarios");
    let cwd = fresh_dir("outliers_docs");
    let mut checked = 0;
    for entry in fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = success(&recede(
                &cwd,
                &["scenario", "check", path.to_str().unwrap()],
            ));
            assert!(out.contains("valid scenario"), "{}: {out}", path.display());
            checked += 1;
        }
    }
    assert!(checked >= 5, "{checked} files in {}", dir.display());
}
