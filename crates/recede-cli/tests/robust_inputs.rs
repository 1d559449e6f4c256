//! Regression tests of issue 11's input classes: unbounded and truncated input files,
//! readable messages, the solver's obstacle capacity named as `obstacles` (defect 2), seed
//! ranges past u64::MAX (defect 10) and jobs too big for the machine.

mod cli_support;

use std::fs;

use cli_support::{bad_input, entries, fresh_dir, recede, success};

fn seed_toml(cwd: &std::path::Path) -> String {
    success(&recede(cwd, &["scenario", "show", "seed"]))
}

#[test]
fn endless_and_huge_input_files_are_refused_with_a_message() {
    let cwd = fresh_dir("robust_caps");
    let err = bad_input(&recede(&cwd, &["scenario", "check", "/dev/zero"]));
    assert!(
        err.contains("/dev/zero") && err.contains("larger than 1 MiB"),
        "{err}"
    );
    let err = bad_input(&recede(
        &cwd,
        &["run", "--noise", "/dev/zero", "--no-plots"],
    ));
    assert!(
        err.contains("--noise") && err.contains("larger than"),
        "{err}"
    );
    // A big file of valid-looking text.
    let mut big = seed_toml(&cwd);
    while big.len() < 1_100_000 {
        big.push_str("# padding padding padding padding padding padding padding padding\n");
    }
    fs::write(cwd.join("big.toml"), big).unwrap();
    let err = bad_input(&recede(&cwd, &["run", "-s", "big.toml", "--no-plots"]));
    assert!(err.contains("big.toml") && err.contains("1 MiB"), "{err}");
    assert_eq!(entries(&cwd), ["big.toml"]);
}

#[test]
fn a_noise_file_cut_short_is_refused() {
    let cwd = fresh_dir("robust_truncated_noise");
    success(&recede(
        &cwd,
        &["run", "-s", "workshop", "--no-plots", "--out", "r"],
    ));
    let noise = fs::read_to_string(cwd.join("r/noise.csv")).unwrap();
    assert!(noise.ends_with('\n'));
    // Cut inside the last number: still parses as a number, but it is not what was written.
    let cut = &noise[..noise.len() - 3];
    fs::write(cwd.join("cut.csv"), cut).unwrap();
    let err = bad_input(&recede(
        &cwd,
        &[
            "run",
            "-s",
            "workshop",
            "--noise",
            "cut.csv",
            "--no-plots",
            "--out",
            "x",
        ],
    ));
    assert!(
        err.contains("cut.csv") && err.contains("cut short"),
        "{err}"
    );
    // The complete file replays.
    success(&recede(
        &cwd,
        &[
            "run",
            "-s",
            "workshop",
            "--noise",
            "r/noise.csv",
            "--no-plots",
            "--out",
            "y",
        ],
    ));
}

#[test]
fn messages_are_readable() {
    let cwd = fresh_dir("robust_messages");
    let seed = seed_toml(&cwd);
    // A missing field is named on the first line.
    let missing: String = seed
        .lines()
        .filter(|l| !l.starts_with("goal_tolerance"))
        .map(|l| format!("{l}\n"))
        .collect();
    fs::write(cwd.join("missing.toml"), missing).unwrap();
    let err = bad_input(&recede(&cwd, &["scenario", "check", "missing.toml"]));
    let first = err.lines().next().unwrap();
    assert!(first.contains("missing field `goal_tolerance`"), "{err}");
    // A 309-digit number is printed compactly.
    let huge = format!("1{}", "0".repeat(308));
    fs::write(
        cwd.join("dt.toml"),
        seed.replace("dt = 0.1 ", &format!("dt = {huge}.0 ")),
    )
    .unwrap();
    let err = bad_input(&recede(&cwd, &["scenario", "check", "dt.toml"]));
    assert!(!err.contains(&huge[..40]), "{err}");
    assert!(err.contains("1e308"), "{err}");
    // A long offending line is not echoed whole.
    let long = format!("bogus = [{}1]\n", "1, ".repeat(2000));
    fs::write(cwd.join("long.toml"), format!("{long}{seed}")).unwrap();
    let err = bad_input(&recede(&cwd, &["scenario", "check", "long.toml"]));
    assert!(
        err.lines()
            .next()
            .unwrap()
            .contains("unknown field `bogus`"),
        "{err}"
    );
    for line in err.lines() {
        assert!(
            line.chars().count() <= 600 + 40,
            "{} chars",
            line.chars().count()
        );
    }
    assert!(err.len() < 3000, "{err}");
    // A file that is not UTF-8 gets the byte offset.
    let mut bytes = b"name = \"s\"\ndescription = \"caf".to_vec();
    bytes.push(0xe9);
    bytes.extend_from_slice(b"\"\n");
    fs::write(cwd.join("latin1.toml"), bytes).unwrap();
    let err = bad_input(&recede(&cwd, &["scenario", "check", "latin1.toml"]));
    assert!(
        err.contains("byte 29") && err.contains("line 2, column 19"),
        "{err}"
    );
}

#[test]
fn more_obstacles_than_the_solver_holds_are_named_as_obstacles() {
    let cwd = fresh_dir("robust_obstacles");
    let mut text = seed_toml(&cwd);
    for k in 0..17 {
        text.push_str(&format!(
            "\n[[obstacles]]\nx = {}\ny = -3.5\ndiameter = 0.1\n",
            -3.5 + 0.4 * f64::from(k)
        ));
    }
    fs::write(cwd.join("many.toml"), text).unwrap();
    for args in [
        &["scenario", "check", "many.toml"][..],
        &["run", "-s", "many.toml", "--no-plots"][..],
        &["montecarlo", "-s", "many.toml", "-n", "2"][..],
        &["plan", "-s", "many.toml", "--state", "0,0,0"][..],
    ] {
        let err = bad_input(&recede(&cwd, args));
        assert!(
            err.contains("obstacles") && err.contains("17"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("num_path"), "{err}");
    }
    assert_eq!(entries(&cwd), ["many.toml"]);
}

#[test]
fn seed_ranges_past_the_largest_seed_are_refused() {
    let cwd = fresh_dir("robust_seeds");
    let max = u64::MAX.to_string();
    let near = (u64::MAX - 1).to_string();
    for (seed, runs) in [(&max[..], "1"), (&near[..], "5")] {
        let err = bad_input(&recede(
            &cwd,
            &[
                "montecarlo",
                "-s",
                "workshop",
                "--seed",
                seed,
                "-n",
                runs,
                "--out",
                "mc",
            ],
        ));
        assert!(err.contains("--seed") && err.contains("--runs"), "{err}");
        assert!(!err.contains("at least 1"), "{err}");
    }
    // The last valid range runs exactly the seeds asked for.
    let last = (u64::MAX - 2).to_string();
    let table = success(&recede(
        &cwd,
        &[
            "montecarlo",
            "-s",
            "workshop",
            "--seed",
            &last,
            "-n",
            "2",
            "--out",
            "mc",
        ],
    ));
    assert!(table.contains("(2 runs"), "{table}");
    assert!(table.contains(&format!("seeds {last}..={near}")), "{table}");
}

#[test]
fn jobs_too_big_for_the_machine_are_refused_with_the_numbers() {
    let cwd = fresh_dir("robust_too_big");
    let text = seed_toml(&cwd)
        .replace(
            "horizon = 30                         # N",
            "horizon = 10000",
        )
        .replace("duration = 40.0", "duration = 100000.0");
    fs::write(cwd.join("huge.toml"), text).unwrap();
    for args in [
        &["run", "-s", "huge.toml", "--no-plots"][..],
        &["montecarlo", "-s", "huge.toml", "-n", "4"][..],
    ] {
        let err = bad_input(&recede(&cwd, args));
        assert!(err.contains("too big") && err.contains("GiB"), "{err}");
        assert!(
            err.contains("horizon 10000") && err.contains("1000000 steps"),
            "{err}"
        );
    }
    assert_eq!(entries(&cwd), ["huge.toml"]);
}
