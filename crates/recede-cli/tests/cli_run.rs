//! `recede run`: the run folder, determinism, noise replay and the built-in scenarios.

mod cli_support;

use std::fs;
use std::path::Path;

use cli_support::*;

const RUN_FILES: [&str; 4] = ["steps.csv", "summary.json", "noise.csv", "scenario.toml"];
const REPORT_FILES: [&str; 12] = [
    "sensor.png",
    "sensor.svg",
    "states.png",
    "states.svg",
    "path.png",
    "path.svg",
    "controls.png",
    "controls.svg",
    "solve_times.png",
    "solve_times.svg",
    "animation.gif",
    "index.html",
];

/// The checks every complete run folder passes; returns `summary.json`.
fn check_run_folder(run: &Path, scenario: &str) -> serde_json::Value {
    for f in RUN_FILES {
        assert!(run.join(f).is_file(), "{} has no {f}", run.display());
    }
    let s = summary(run);
    assert_eq!(s["scenario"]["name"], scenario);
    assert_eq!(s["recede_version"], env!("CARGO_PKG_VERSION"));
    let steps = s["summary"]["steps"].as_u64().unwrap() as usize;
    let csv = fs::read_to_string(run.join("steps.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("step,t,truth_px,truth_py,truth_theta,est_px"));
    assert!(header.ends_with("mhe_status,mhe_iterations,mhe_fallback"));
    let columns = header.split(',').count();
    assert_eq!(columns, DETERMINISTIC_COLUMNS);
    assert_eq!(lines.clone().count(), steps);
    for (k, line) in lines.enumerate() {
        assert_eq!(line.split(',').count(), columns, "row {k}: {line}");
        assert!(line.starts_with(&format!("{k},")), "row {k}: {line}");
    }
    let noise = fs::read_to_string(run.join("noise.csv")).unwrap();
    assert!(noise.starts_with("step,dv,domega,dr,dalpha\n"));
    assert_eq!(noise.lines().count(), steps + 1);
    // Nothing else is left next to the run folder (no staging folder).
    let parent = run.parent().unwrap();
    for e in entries(parent) {
        assert!(!e.starts_with('.'), "{e} left in {}", parent.display());
    }
    s
}

#[test]
fn run_without_arguments_reaches_the_seed_goal_and_writes_everything() {
    let cwd = fresh_dir("run_no_args");
    let stdout = success(&recede(&cwd, &["run"]));
    for label in [
        "steps",
        "reached at t =",
        "final distance",
        "estimation RMSE",
        "MPC",
        "MHE",
        "runs/seed-seed0",
    ] {
        assert!(stdout.contains(label), "{label:?} missing from\n{stdout}");
    }
    let run = cwd.join("runs/seed-seed0");
    let s = check_run_folder(&run, "seed");
    assert_eq!(s["seed"], 0);
    assert_eq!(s["summary"]["reached_goal"], true);
    assert!(s["summary"]["final_estimate_distance"].as_f64().unwrap() <= 0.005);
    assert!(s["summary"]["mpc_time"]["median"].as_f64().unwrap() > 0.0);
    assert_eq!(
        fs::read_to_string(run.join("scenario.toml")).unwrap(),
        recede::scenario::builtin_toml("seed").unwrap()
    );
    for f in REPORT_FILES {
        let meta = fs::metadata(run.join(f)).unwrap_or_else(|_| panic!("no {f}"));
        assert!(meta.len() > 0, "{f} is empty");
    }

    // A second run does not overwrite it: exit 2, the folder as it was.
    let before = fs::read(run.join("steps.csv")).unwrap();
    let err = bad_input(&recede(&cwd, &["run"]));
    assert!(
        err.contains("already exists") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(fs::read(run.join("steps.csv")).unwrap(), before);
    assert_eq!(entries(&cwd.join("runs")), ["seed-seed0"]);

    // The same seed again (explicitly, without timing): the same run.
    success(&recede(
        &cwd,
        &[
            "run",
            "--seed",
            "0",
            "--no-plots",
            "--no-timing",
            "--out",
            "b",
        ],
    ));
    let b = cwd.join("b");
    check_run_folder(&b, "seed");
    // The same seed gives a byte-identical steps.csv, timed or not; the solve times are in
    // timing.csv, which --no-timing leaves out.
    assert_eq!(
        fs::read(run.join("steps.csv")).unwrap(),
        fs::read(b.join("steps.csv")).unwrap()
    );
    let timing = fs::read_to_string(run.join("timing.csv")).unwrap();
    assert!(timing.starts_with("step,mpc_solve_us,mhe_solve_us\n"));
    assert_eq!(
        timing.lines().count(),
        summary(&run)["summary"]["steps"].as_u64().unwrap() as usize + 1
    );
    assert!(!b.join("timing.csv").exists());
    assert_eq!(summary_without_timing(&run), summary_without_timing(&b));
    assert_eq!(summary(&b)["timing"], serde_json::Value::Null);
    assert_eq!(summary(&b)["summary"]["mpc_time"], serde_json::Value::Null);
    for f in ["noise.csv", "scenario.toml"] {
        assert_eq!(
            fs::read(run.join(f)).unwrap(),
            fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn no_timing_runs_are_byte_identical() {
    let cwd = fresh_dir("run_no_timing");
    for out in ["a", "b"] {
        success(&recede(
            &cwd,
            &[
                "run",
                "--scenario",
                "workshop",
                "--seed",
                "9",
                "--no-plots",
                "--no-timing",
                "--out",
                out,
            ],
        ));
    }
    for f in RUN_FILES {
        assert_eq!(
            fs::read(cwd.join("a").join(f)).unwrap(),
            fs::read(cwd.join("b").join(f)).unwrap(),
            "{f} differs"
        );
    }
    // Another seed, another run.
    success(&recede(
        &cwd,
        &[
            "run",
            "--scenario",
            "workshop",
            "--seed",
            "10",
            "--no-plots",
            "--out",
            "c",
        ],
    ));
    assert_ne!(
        fs::read(cwd.join("a/noise.csv")).unwrap(),
        fs::read(cwd.join("c/noise.csv")).unwrap()
    );
}

#[test]
fn replaying_the_noise_file_reproduces_the_run() {
    let cwd = fresh_dir("run_replay");
    success(&recede(
        &cwd,
        &[
            "run",
            "--scenario",
            "workshop",
            "--seed",
            "11",
            "--no-plots",
        ],
    ));
    let original = cwd.join("runs/workshop-seed11");
    check_run_folder(&original, "workshop");
    let noise = original.join("noise.csv");
    let stdout = success(&recede(
        &cwd,
        &[
            "run",
            "--scenario",
            "workshop",
            "--noise",
            noise.to_str().unwrap(),
            "--no-plots",
        ],
    ));
    assert!(stdout.contains("noise replayed from"), "{stdout}");
    let replay = cwd.join("runs/workshop-replay-noise");
    let s = check_run_folder(&replay, "workshop");
    assert_eq!(s["seed"], serde_json::Value::Null);
    assert_eq!(s["noise"]["kind"], "replay");
    let a = fs::read_to_string(original.join("steps.csv")).unwrap();
    let b = fs::read_to_string(replay.join("steps.csv")).unwrap();
    assert_eq!(
        leading_columns(&a, DETERMINISTIC_COLUMNS),
        leading_columns(&b, DETERMINISTIC_COLUMNS)
    );
    assert_eq!(
        fs::read(original.join("noise.csv")).unwrap(),
        fs::read(replay.join("noise.csv")).unwrap()
    );
    assert_eq!(
        summary_without_timing(&original)["summary"],
        summary_without_timing(&replay)["summary"]
    );
    assert_eq!(
        summary(&original)["final_truth"],
        summary(&replay)["final_truth"]
    );

    // A replay shorter than the run is bad input, and leaves no folder.
    let short = cwd.join("short.csv");
    let text = fs::read_to_string(&noise).unwrap();
    // Complete rows (each ends with a line end: a file cut inside a row is refused).
    let rows: String = text.lines().take(6).map(|l| format!("{l}\n")).collect();
    fs::write(&short, rows).unwrap();
    let err = bad_input(&recede(
        &cwd,
        &[
            "run",
            "--scenario",
            "workshop",
            "--noise",
            "short.csv",
            "--no-plots",
        ],
    ));
    assert!(
        err.contains("short.csv") && err.contains("no row for step 5"),
        "{err}"
    );
    assert_eq!(
        entries(&cwd.join("runs")),
        ["workshop-replay-noise", "workshop-seed11"]
    );
}

#[test]
fn force_replaces_only_run_folders() {
    let cwd = fresh_dir("run_force");
    let args = [
        "run",
        "--scenario",
        "workshop",
        "--no-plots",
        "--out",
        "out/w",
    ];
    success(&recede(&cwd, &args));
    let first = fs::read(cwd.join("out/w/steps.csv")).unwrap();
    bad_input(&recede(&cwd, &args));
    let mut forced = args.to_vec();
    forced.push("--force");
    success(&recede(&cwd, &forced));
    assert_eq!(entries(&cwd.join("out")), ["w"]);
    let second = fs::read(cwd.join("out/w/steps.csv")).unwrap();
    assert_eq!(
        leading_columns(std::str::from_utf8(&first).unwrap(), DETERMINISTIC_COLUMNS),
        leading_columns(std::str::from_utf8(&second).unwrap(), DETERMINISTIC_COLUMNS)
    );

    // A folder that is not a run folder is never replaced, even with --force.
    fs::create_dir_all(cwd.join("mine")).unwrap();
    fs::write(cwd.join("mine/notes.txt"), "keep me").unwrap();
    let err = bad_input(&recede(
        &cwd,
        &[
            "run",
            "--scenario",
            "workshop",
            "--no-plots",
            "--out",
            "mine",
            "--force",
        ],
    ));
    assert!(err.contains("not a recede run folder"), "{err}");
    assert_eq!(entries(&cwd.join("mine")), ["notes.txt"]);
    // Nor is a file, nor a path that names no folder.
    fs::write(cwd.join("file"), "x").unwrap();
    bad_input(&recede(&cwd, &["run", "--out", "file", "--force"]));
    bad_input(&recede(&cwd, &["run", "--out", "."]));
    assert_eq!(entries(&cwd), ["file", "mine", "out"]);
}

#[test]
fn a_folder_that_cannot_be_written_is_a_failure() {
    let cwd = fresh_dir("run_unwritable");
    // /proc refuses new folders, even to root.
    let out = recede(
        &cwd,
        &[
            "run",
            "--scenario",
            "workshop",
            "--no-plots",
            "--out",
            "/proc/recede-run",
        ],
    );
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.starts_with("error: cannot write /proc/"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(entries(&cwd).is_empty());
}

fn reaches_goal(scenario: &str) {
    let cwd = fresh_dir(&format!("run_{scenario}"));
    let stdout = success(&recede(
        &cwd,
        &["run", "--scenario", scenario, "--no-plots"],
    ));
    let run = cwd.join(format!("runs/{scenario}-seed0"));
    let s = check_run_folder(&run, scenario);
    assert_eq!(
        s["summary"]["reached_goal"], true,
        "{scenario} did not reach its goal:\n{stdout}"
    );
    assert!(stdout.contains("reached at t ="), "{stdout}");
    // The stop criterion is on the estimate: the ground truth must be there too (a lost
    // heading estimate once let a run "arrive" 1.7 away from the goal).
    let tol = s["scenario"]["goal_tolerance"].as_f64().unwrap();
    let truth = s["summary"]["final_truth_distance"].as_f64().unwrap();
    assert!(
        truth <= (2.5 * tol).max(0.2),
        "{scenario}: ground truth {truth} from the goal:\n{stdout}"
    );
    for f in REPORT_FILES {
        assert!(!run.join(f).exists(), "--no-plots wrote {f}");
    }
}

#[test]
fn workshop_reaches_its_goal() {
    reaches_goal("workshop");
}

#[test]
fn tracking_reaches_its_goal() {
    reaches_goal("tracking");
}

#[test]
fn obstacle_reaches_its_goal() {
    reaches_goal("obstacle");
}

#[test]
fn a_scenario_file_runs_and_is_copied() {
    let cwd = fresh_dir("run_file");
    let text = recede::scenario::builtin_toml("workshop")
        .unwrap()
        .replace("name = \"workshop\"", "name = \"my-workshop\"");
    fs::write(cwd.join("mine.toml"), &text).unwrap();
    success(&recede(
        &cwd,
        &["run", "--scenario", "mine.toml", "--no-plots"],
    ));
    let run = cwd.join("runs/my-workshop-seed0");
    let s = check_run_folder(&run, "my-workshop");
    assert_eq!(s["scenario_source"], "mine.toml");
    assert_eq!(fs::read_to_string(run.join("scenario.toml")).unwrap(), text);
    // Open bounds survive in JSON as strings.
    assert_eq!(s["scenario"]["mpc"]["state_lower"][2], "-inf");
    assert_eq!(s["scenario"]["mpc"]["state_upper"][2], "inf");
}
