//! Regression tests of issue 11's output classes: `--force` never removes what recede did
//! not write (defect 7), `montecarlo --out` follows the rules of `run --out`, checked
//! before any work (defect 8), long `--out` names are refused up front (defect 9), an
//! interruption leaves no staging folder and stale ones are cleaned (defect 11), and a
//! closed stdout ends quietly.

mod cli_support;

use std::fs;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use cli_support::{bad_input, describe, entries, fresh_dir, recede, success, BIN};

const FAST: [&str; 4] = ["--scenario", "workshop", "--no-plots", "--no-timing"];

fn run_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["run"];
    v.extend(FAST);
    v.extend(["--out", out]);
    v.extend(extra);
    v
}

#[test]
fn force_replaces_only_what_recede_wrote() {
    let cwd = fresh_dir("robust_force");
    // A folder that merely holds a summary.json is not a run folder.
    fs::create_dir(cwd.join("look-alike")).unwrap();
    fs::write(cwd.join("look-alike/summary.json"), "{}").unwrap();
    fs::write(cwd.join("look-alike/thesis.tex"), "mine").unwrap();
    let err = bad_input(&recede(&cwd, &run_args("look-alike", &["--force"])));
    assert!(err.contains("not a recede run folder"), "{err}");
    assert_eq!(
        entries(&cwd.join("look-alike")),
        ["summary.json", "thesis.tex"]
    );

    // A run folder with a user's files added: refused, and the files are kept.
    success(&recede(&cwd, &run_args("r", &[])));
    fs::write(cwd.join("r/notes.txt"), "keep me").unwrap();
    fs::create_dir(cwd.join("r/analysis")).unwrap();
    fs::write(cwd.join("r/analysis/plot.py"), "print()").unwrap();
    let err = bad_input(&recede(&cwd, &run_args("r", &["--force"])));
    assert!(
        err.contains("did not write") && err.contains("notes.txt"),
        "{err}"
    );
    assert!(err.contains("analysis/"), "{err}");
    assert_eq!(
        fs::read_to_string(cwd.join("r/notes.txt")).unwrap(),
        "keep me"
    );
    assert!(cwd.join("r/analysis/plot.py").is_file());

    // A file recede wrote but the user changed: refused too.
    fs::remove_file(cwd.join("r/notes.txt")).unwrap();
    fs::remove_dir_all(cwd.join("r/analysis")).unwrap();
    fs::write(cwd.join("r/steps.csv"), "edited by hand\n").unwrap();
    let err = bad_input(&recede(&cwd, &run_args("r", &["--force"])));
    assert!(
        err.contains("changed") && err.contains("steps.csv"),
        "{err}"
    );
    assert_eq!(
        fs::read_to_string(cwd.join("r/steps.csv")).unwrap(),
        "edited by hand\n"
    );

    // Untouched, it is replaced.
    fs::remove_dir_all(cwd.join("r")).unwrap();
    success(&recede(&cwd, &run_args("r", &[])));
    success(&recede(&cwd, &run_args("r", &["--force"])));
    assert!(cwd.join("r/.recede-manifest").is_file());
    for e in entries(&cwd) {
        assert!(!e.starts_with('.'), "{e} left behind");
    }
}

#[test]
fn montecarlo_out_is_checked_before_any_work() {
    let cwd = fresh_dir("robust_mc_out");
    // An existing file: exit 2 at once (a 10^6-run job would take hours).
    fs::write(cwd.join("runs.csv"), "my own data\n").unwrap();
    let started = Instant::now();
    let err = bad_input(&recede(
        &cwd,
        &[
            "montecarlo",
            "-s",
            "workshop",
            "-n",
            "1000000",
            "--out",
            "runs.csv",
        ],
    ));
    assert!(err.contains("not a folder"), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "checked before the runs"
    );
    assert_eq!(
        fs::read_to_string(cwd.join("runs.csv")).unwrap(),
        "my own data\n"
    );

    // A folder holding a user's runs.csv is never written into.
    fs::create_dir(cwd.join("study")).unwrap();
    fs::write(cwd.join("study/runs.csv"), "mine\n").unwrap();
    for force in [false, true] {
        let mut args = vec!["montecarlo", "-s", "workshop", "-n", "2", "--out", "study"];
        if force {
            args.push("--force");
        }
        bad_input(&recede(&cwd, &args));
        assert_eq!(
            fs::read_to_string(cwd.join("study/runs.csv")).unwrap(),
            "mine\n"
        );
    }
    // Nor is a run folder.
    success(&recede(&cwd, &run_args("run1", &[])));
    let summary = fs::read(cwd.join("run1/summary.json")).unwrap();
    bad_input(&recede(
        &cwd,
        &["montecarlo", "-s", "workshop", "-n", "2", "--out", "run1"],
    ));
    assert_eq!(fs::read(cwd.join("run1/summary.json")).unwrap(), summary);

    // Its own folder: again only with --force.
    let args = ["montecarlo", "-s", "workshop", "-n", "2", "--out", "mc"];
    success(&recede(&cwd, &args));
    bad_input(&recede(&cwd, &args));
    let mut forced = args.to_vec();
    forced.push("--force");
    success(&recede(&cwd, &forced));
}

#[test]
fn long_out_names_are_refused_before_any_work() {
    let cwd = fresh_dir("robust_long_out");
    let long = "n".repeat(256);
    for cmd in [
        &run_args(&long, &[])[..],
        &["montecarlo", "-n", "2", "--out", &long],
    ] {
        let err = bad_input(&recede(&cwd, cmd));
        assert!(err.contains("256 bytes") && err.contains("--out"), "{err}");
    }
    // 255 bytes is a valid name: the hidden staging name must not push it over the limit.
    let max = "m".repeat(255);
    success(&recede(&cwd, &run_args(&max, &[])));
    assert!(cwd.join(&max).join("summary.json").is_file());
    assert_eq!(entries(&cwd), [max]);
}

#[test]
fn an_interrupted_run_leaves_no_staging_folder() {
    let cwd = fresh_dir("robust_sigterm");
    // Slow enough to be caught while its figures are drawn: 4000 steps, never at the goal.
    let text = success(&recede(&cwd, &["scenario", "show", "seed"]));
    let text = text
        .replace("duration = 40.0", "duration = 400.0")
        .replace("goal_tolerance = 0.005", "goal_tolerance = 1e-12");
    fs::write(cwd.join("long.toml"), text).unwrap();
    let mut caught = false;
    for signal in ["TERM", "INT"] {
        let mut child = Command::new(BIN)
            .args(["run", "-s", "long.toml", "--out", "r"])
            .current_dir(&cwd)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let started = Instant::now();
        let staging = loop {
            let found = entries(&cwd).into_iter().find(|e| e.contains(".partial-"));
            if found.is_some() || started.elapsed() > Duration::from_secs(120) {
                break found;
            }
            if child.try_wait().unwrap().is_some() {
                break None;
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        if staging.is_some() {
            caught = true;
            let pid = child.id().to_string();
            let _ = Command::new("kill")
                .args([format!("-{signal}"), pid])
                .status();
        }
        let out = child.wait_with_output().unwrap();
        if staging.is_some() {
            assert_eq!(out.status.code(), Some(130), "{}", describe(&out));
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains("interrupted"), "{err}");
        }
        let left: Vec<String> = entries(&cwd)
            .into_iter()
            .filter(|e| e.starts_with('.'))
            .collect();
        assert!(left.is_empty(), "SIG{signal} left {left:?}");
        let _ = fs::remove_dir_all(cwd.join("r"));
    }
    assert!(caught, "the run was never caught while writing its folder");
}

#[test]
fn stale_staging_folders_of_dead_processes_are_removed() {
    let cwd = fresh_dir("robust_stale");
    // Process ids on Linux stay below 2^22: 4294967295 is never running.
    let stale = ".r~12345678.partial-4294967295";
    fs::create_dir(cwd.join(stale)).unwrap();
    fs::write(cwd.join(stale).join(".recede-staging"), "4294967295\nr\n").unwrap();
    fs::write(cwd.join(stale).join("steps.csv"), "half").unwrap();
    // Without recede's marker it is not recede's: kept.
    let foreign = ".backup.partial-4294967295";
    fs::create_dir(cwd.join(foreign)).unwrap();
    fs::write(cwd.join(foreign).join("data"), "x").unwrap();
    success(&recede(&cwd, &run_args("r", &[])));
    let names = entries(&cwd);
    assert!(!names.contains(&stale.to_string()), "{names:?}");
    assert!(names.contains(&foreign.to_string()), "{names:?}");
}

#[test]
fn a_closed_stdout_ends_quietly() {
    let cwd = fresh_dir("robust_pipe");
    for args in [
        &["montecarlo", "-s", "workshop", "-n", "3", "--out", "mc"][..],
        &["scenario", "show", "seed"][..],
        &run_args("r", &[])[..],
    ] {
        let mut child = Command::new(BIN)
            .args(args)
            .current_dir(&cwd)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes away before anything is printed (`| head -0`).
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{args:?}: {}", describe(&out));
        assert!(out.stderr.is_empty(), "{args:?}: {}", describe(&out));
    }
}
