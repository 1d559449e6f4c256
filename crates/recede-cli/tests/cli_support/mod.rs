//! Helpers for the tests that run the `recede` binary.

#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_recede");

/// An empty folder for one test, under Cargo's temporary folder for integration tests.
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("cli")
        .join(name);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// A file under `tests/data/`.
pub fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(rel)
}

/// Runs `recede ARGS` with `cwd` as the working directory.
pub fn recede(cwd: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("the recede binary runs")
}

/// Stdout and stderr as text, for assertion messages.
pub fn describe(out: &Output) -> String {
    format!(
        "exit {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Asserts success and returns stdout.
pub fn success(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(0), "{}", describe(out));
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// Asserts exit code 2 with a one-message `error: ...` on stderr and no panic; returns
/// stderr.
pub fn bad_input(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(2), "{}", describe(out));
    let err = String::from_utf8(out.stderr.clone()).unwrap();
    assert!(err.starts_with("error: "), "{}", describe(out));
    assert!(!err.contains("panicked"), "{}", describe(out));
    assert!(!err.contains("RUST_BACKTRACE"), "{}", describe(out));
    err
}

/// Asserts that `scenario check`, `run` and `montecarlo` each refuse the scenario file
/// `file` in `cwd` with exit 2 and a message containing `expected`, and leave nothing but
/// that file behind.
pub fn refused_by_every_command(cwd: &Path, file: &Path, expected: &str) {
    let path = file.to_str().unwrap();
    let name = file.file_name().unwrap().to_string_lossy().into_owned();
    for args in [
        vec!["scenario", "check", path],
        vec!["run", "--scenario", path, "--no-plots"],
        vec!["montecarlo", "--scenario", path, "--runs", "2"],
    ] {
        let err = bad_input(&recede(cwd, &args));
        assert!(
            err.contains(expected),
            "{args:?}: {expected:?} missing from\n{err}"
        );
        assert_eq!(entries(cwd), [name.as_str()], "{args:?} left files behind");
    }
}

/// The names in `dir`, sorted (hidden ones included).
pub fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The first `columns` columns of every line of a CSV text.
pub fn leading_columns(text: &str, columns: usize) -> String {
    text.lines()
        .map(|l| l.split(',').take(columns).collect::<Vec<_>>().join(","))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The number of columns of `steps.csv` (all reproduced bit for bit by a seed; the solve
/// times are in `timing.csv`).
pub const DETERMINISTIC_COLUMNS: usize = 25;

/// Parses `summary.json` of a run folder.
pub fn summary(run: &Path) -> serde_json::Value {
    let text = fs::read_to_string(run.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// `summary.json` without its wall-clock fields.
pub fn summary_without_timing(run: &Path) -> serde_json::Value {
    let mut v = summary(run);
    let map = v.as_object_mut().unwrap();
    map.remove("timing");
    map.remove("timing_recorded");
    let s = map.get_mut("summary").unwrap().as_object_mut().unwrap();
    s.remove("mpc_time");
    s.remove("estimator_time");
    v
}
