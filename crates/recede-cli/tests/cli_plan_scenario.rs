//! `recede plan`, `recede scenario list | show | check`, help and version.

mod cli_support;

use std::fs;

use cli_support::*;

#[test]
fn plan_json_from_a_negative_state() {
    let cwd = fresh_dir("plan_json");
    let stdout = success(&recede(
        &cwd,
        &[
            "plan",
            "--scenario",
            "seed",
            "--state",
            "-2,1.5,-2.5",
            "--json",
        ],
    ));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["status"], "converged");
    assert_eq!(v["converged"], true);
    let states = v["states"].as_array().unwrap();
    assert_eq!(states.len(), 31);
    assert_eq!(v["controls"].as_array().unwrap().len(), 30);
    assert_eq!(states[0], serde_json::json!([-2.0, 1.5, -2.5]));
    assert!(v["objective"].as_f64().unwrap() > 0.0);
    assert!(v["iterations"].as_u64().unwrap() > 0);
    for r in ["stationarity", "feasibility", "complementarity"] {
        let x = v["kkt"][r].as_f64().unwrap();
        assert!((0.0..1e-6).contains(&x), "{r} = {x}");
    }
    // The control bounds hold on the plan.
    for u in v["controls"].as_array().unwrap() {
        assert!(u[0].as_f64().unwrap().abs() <= 0.6 + 1e-9);
    }
    assert!(entries(&cwd).is_empty(), "plan writes no file");
}

#[test]
fn plan_table_and_equals_sign_form() {
    let cwd = fresh_dir("plan_table");
    let stdout = success(&recede(&cwd, &["plan", "--state=-2,1.5,-2.5"]));
    for label in [
        "status",
        "converged",
        "objective",
        "iterations",
        "KKT residuals",
        "stationarity",
    ] {
        assert!(stdout.contains(label), "{label:?} missing from\n{stdout}");
    }
    // Header plus 31 state rows, the last without a control.
    let rows: Vec<&str> = stdout
        .lines()
        .skip_while(|l| !l.trim_start().starts_with("k "))
        .collect();
    assert_eq!(rows.len(), 32, "{stdout}");
    assert_eq!(rows[31].split_whitespace().count(), 5, "{}", rows[31]);
    assert_eq!(rows[1].split_whitespace().count(), 7, "{}", rows[1]);
}

#[test]
fn plan_around_the_obstacle() {
    let cwd = fresh_dir("plan_obstacle");
    let stdout = success(&recede(
        &cwd,
        &[
            "plan",
            "--scenario",
            "obstacle",
            "--state",
            "0,0,0",
            "--json",
        ],
    ));
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["status"], "converged");
    for s in v["states"].as_array().unwrap() {
        let (x, y) = (s[0].as_f64().unwrap(), s[1].as_f64().unwrap());
        assert!(
            (x - 0.5).hypot(y - 0.5) >= 0.3 - 1e-6,
            "({x}, {y}) in the obstacle"
        );
    }
}

#[test]
fn scenario_list_names_every_builtin() {
    let cwd = fresh_dir("scenario_list");
    let stdout = success(&recede(&cwd, &["scenario", "list"]));
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), recede::scenario::builtin_names().len());
    for (line, name) in lines.iter().zip(recede::scenario::builtin_names()) {
        assert!(line.starts_with(name), "{line}");
        assert!(line.len() > name.len() + 10, "no description: {line}");
    }
}

#[test]
fn scenario_show_round_trips_through_run() {
    let cwd = fresh_dir("scenario_show");
    for &name in recede::scenario::builtin_names() {
        let text = success(&recede(&cwd, &["scenario", "show", name]));
        assert_eq!(text, recede::scenario::builtin_toml(name).unwrap());
        let file = cwd.join(format!("{name}.toml"));
        fs::write(&file, &text).unwrap();
        let check = success(&recede(
            &cwd,
            &["scenario", "check", file.to_str().unwrap()],
        ));
        assert!(check.contains("valid scenario"), "{check}");
        // What `show` printed is what `run --scenario FILE` and `plan` accept unchanged,
        // planning from the scenario's own start (one number per state of its model).
        let start = recede::scenario::Scenario::builtin(name).unwrap().start;
        let state = start
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let plan = success(&recede(
            &cwd,
            &[
                "plan",
                "--scenario",
                file.to_str().unwrap(),
                &format!("--state={state}"),
                "--json",
            ],
        ));
        let v: serde_json::Value = serde_json::from_str(&plan).unwrap();
        assert_eq!(v["scenario"], name);
    }
    // One full run from a shown file (the fast workshop preset).
    success(&recede(
        &cwd,
        &[
            "run",
            "--scenario",
            "workshop.toml",
            "--no-plots",
            "--out",
            "w",
        ],
    ));
    assert_eq!(
        fs::read_to_string(cwd.join("w/scenario.toml")).unwrap(),
        recede::scenario::builtin_toml("workshop").unwrap()
    );
}

#[test]
fn help_and_version() {
    let cwd = fresh_dir("help");
    let top = success(&recede(&cwd, &[]));
    assert!(top.contains("Usage: recede"), "{top}");
    for c in ["run", "plan", "scenario"] {
        assert!(top.contains(c), "{c} missing from\n{top}");
    }
    assert_eq!(success(&recede(&cwd, &["--help"])), top);
    for args in [
        &["run", "--help"][..],
        &["plan", "--help"][..],
        &["scenario", "--help"][..],
        &["scenario", "show", "--help"][..],
        &["help", "run"][..],
    ] {
        let text = success(&recede(&cwd, args));
        assert!(text.contains("Usage: recede"), "{args:?}:\n{text}");
    }
    let run_help = success(&recede(&cwd, &["run", "--help"]));
    for flag in [
        "--scenario",
        "--seed",
        "--noise",
        "--out",
        "--force",
        "--no-plots",
        "--no-timing",
    ] {
        assert!(run_help.contains(flag), "{flag} missing from run --help");
    }
    let version = success(&recede(&cwd, &["--version"]));
    assert_eq!(
        version.trim(),
        format!("recede {}", env!("CARGO_PKG_VERSION"))
    );
    assert!(entries(&cwd).is_empty());
}

#[test]
fn a_closed_pipe_is_not_an_error() {
    use std::io::Read;
    use std::process::{Command, Stdio};
    let mut child = Command::new(BIN)
        .args(["scenario", "show", "seed"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(status.code(), Some(0), "{err}");
}
