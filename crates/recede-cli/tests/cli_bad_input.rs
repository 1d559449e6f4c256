//! Bad input: exit code 2, `error: <field>: <reason>` on stderr, no panic,
//! and nothing written.

mod cli_support;

use std::fs;
use std::path::Path;

use cli_support::*;

/// Each file of `tests/data/bad/` and what its error message must contain.
const BAD_SCENARIOS: &[(&str, &[&str])] = &[
    ("unknown_field.toml", &["unknown field", "max_speed"]),
    (
        "wrong_type.toml",
        &["invalid type", "horizon", "expected usize"],
    ),
    ("missing_field.toml", &["missing field", "dt"]),
    ("not_toml.toml", &["TOML parse error", "line 18"]),
    (
        "zero_weight.toml",
        &["mpc.control_weight[0]", "must be positive", "0"],
    ),
    (
        "negative_weight.toml",
        &["mpc.state_weight[1]", "must not be negative", "-5"],
    ),
    (
        "zero_noise_std.toml",
        &["noise.sensor_std[0]", "must be positive"],
    ),
    (
        "negative_noise_std.toml",
        &["noise.actuator_std[0]", "must be positive", "-0.001"],
    ),
    ("zero_horizon.toml", &["mpc.horizon", "at least 1", "0"]),
    (
        "zero_estimator_horizon.toml",
        &["estimator.horizon", "at least 1"],
    ),
    (
        "lower_above_upper.toml",
        &["mpc.control_lower[0]", "mpc.control_upper[0]", "0.7"],
    ),
    (
        "start_outside_bounds.toml",
        &["start[0]", "outside [-4, 4]", "5"],
    ),
    ("nan_value.toml", &["goal[0]", "nan"]),
    ("infinite_value.toml", &["dt", "must be finite", "inf"]),
    (
        "infinite_weight.toml",
        &["mpc.state_weight[0]", "must be finite", "inf"],
    ),
];

/// Runs `recede ARGS` in an empty folder and checks the bad-input contract; returns stderr.
fn rejected(test: &str, args: &[&str], expected: &[&str]) -> String {
    let cwd = fresh_dir(test);
    let out = recede(&cwd, args);
    let err = bad_input(&out);
    for e in expected {
        assert!(err.contains(e), "{args:?}: {e:?} missing from\n{err}");
    }
    assert!(out.stdout.is_empty(), "{args:?} printed {}", describe(&out));
    let left = entries(&cwd);
    assert!(left.is_empty(), "{args:?} left {left:?} behind");
    err
}

fn abs(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn every_bad_scenario_file_is_rejected_before_anything_runs() {
    let dir = data("bad");
    let mut names: Vec<String> = entries(&dir);
    names.sort();
    let mut listed: Vec<String> = BAD_SCENARIOS.iter().map(|(f, _)| f.to_string()).collect();
    listed.sort();
    assert_eq!(
        names, listed,
        "every file of tests/data/bad/ has a case here"
    );
    for (file, expected) in BAD_SCENARIOS {
        let path = dir.join(file);
        let text = fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("# bad scenario: "), "{file}: first line");
        for command in [&["run"][..], &["plan", "--state", "0,0,0"][..]] {
            let mut args = command.to_vec();
            args.extend(["--scenario", abs(&path)]);
            let err = rejected("bad_scenario", &args, expected);
            assert!(
                err.contains(file),
                "{file}: the message names the file:\n{err}"
            );
        }
        rejected(
            "bad_scenario_check",
            &["scenario", "check", abs(&path)],
            expected,
        );
    }
}

#[test]
fn unknown_scenario_names_are_rejected() {
    let err = rejected(
        "unknown_name",
        &["run", "--scenario", "seeed"],
        &[
            "--scenario",
            "unknown scenario \"seeed\"",
            "seed, workshop, tracking, obstacle",
        ],
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    rejected(
        "unknown_name_show",
        &["scenario", "show", "nope"],
        &["unknown scenario \"nope\""],
    );
    rejected(
        "unknown_name_plan",
        &["plan", "--scenario", "nope", "--state", "0,0,0"],
        &["unknown scenario \"nope\""],
    );
}

#[test]
fn unreadable_scenario_files_are_rejected() {
    rejected(
        "missing_file",
        &["run", "--scenario", "no/such/file.toml"],
        &[
            "cannot read scenario file no/such/file.toml",
            "No such file",
        ],
    );
    let folder = data("bad");
    rejected(
        "folder_as_file",
        &["run", "--scenario", abs(&folder)],
        &["cannot read scenario file", "directory"],
    );
    let not_utf8 = fresh_dir("not_utf8_src").join("binary.toml");
    fs::write(&not_utf8, [0xff, 0xfe, 0x00, 0x41]).unwrap();
    rejected(
        "not_utf8",
        &["run", "--scenario", abs(&not_utf8)],
        &["binary.toml", "UTF-8"],
    );
}

#[test]
fn malformed_noise_files_are_rejected() {
    let cases: &[(&str, &[&str])] = &[
        (
            "bad_header.csv",
            &[
                "line 1",
                "wrong header",
                "dbearing",
                "step,dv,domega,dr,dalpha",
            ],
        ),
        (
            "not_a_number.csv",
            &["line 3", "column 3 (domega)", "not a number", "abc"],
        ),
        (
            "missing_value.csv",
            &["line 2", "column 3 (domega)", "missing value"],
        ),
        ("wrong_step.csv", &["line 3", "expected step 1, found 2"]),
        (
            "nan_value.csv",
            &["line 2", "column 4 (dr)", "must be finite"],
        ),
        (
            "infinite_value.csv",
            &["column 5 (dalpha)", "must be finite"],
        ),
        ("too_few_columns.csv", &["line 2", "expected 5 values"]),
        ("empty.csv", &["empty"]),
        ("header_only.csv", &["no rows"]),
        ("not_utf8.csv", &["UTF-8"]),
        ("too_short.csv", &["no row for step 3", "3 rows"]),
    ];
    let dir = data("bad_noise");
    let mut names = entries(&dir);
    names.sort();
    let mut listed: Vec<String> = cases.iter().map(|(f, _)| f.to_string()).collect();
    listed.sort();
    assert_eq!(
        names, listed,
        "every file of tests/data/bad_noise/ has a case here"
    );
    for (file, expected) in cases {
        let path = dir.join(file);
        let mut want = vec!["--noise", *file];
        want.extend_from_slice(expected);
        rejected(
            "bad_noise",
            &["run", "--noise", abs(&path), "--no-plots"],
            &want,
        );
    }
    rejected(
        "missing_noise",
        &["run", "--noise", "nowhere.csv"],
        &["--noise", "nowhere.csv", "No such file"],
    );
}

#[test]
fn bad_states_are_rejected() {
    let cases: &[(&str, &[&str])] = &[
        ("1,2", &["--state", "expected 3", "found 2"]),
        ("1,2,3,4", &["--state", "found 4"]),
        ("", &["--state", "got nothing"]),
        ("a,0,0", &["--state", "px is not a number"]),
        ("0,0,x", &["--state", "theta is not a number"]),
        ("nan,0,0", &["--state", "px must be finite"]),
        ("0,inf,0", &["--state", "py must be finite"]),
        ("0,-inf,0", &["--state", "py must be finite"]),
        ("5,0,0", &["--state", "px = 5", "outside", "[-4, 4]"]),
        ("0,-4.5,0", &["--state", "py = -4.5", "outside"]),
    ];
    for (state, expected) in cases {
        rejected("bad_state", &["plan", "--state", state], expected);
    }
    rejected(
        "state_in_obstacle",
        &["plan", "--scenario", "obstacle", "--state", "0.5,0.6,0"],
        &["--state", "overlaps obstacles[0]"],
    );
    rejected("no_state", &["plan"], &["--state"]);
}

#[test]
fn bad_options_are_rejected() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["run", "--seed", "-1"], &["--seed", "-1"]),
        (&["run", "--seed", "seven"], &["--seed", "seven"]),
        (&["run", "--seed", "18446744073709551616"], &["--seed"]),
        (
            &["run", "--seed", "1", "--noise", "n.csv"],
            &["--seed", "--noise"],
        ),
        (&["run", "--colour"], &["--colour"]),
        (&["run", "--scenario"], &["--scenario"]),
        (&["fly"], &["fly"]),
        (&["scenario", "show"], &["NAME"]),
    ];
    for (args, expected) in cases {
        rejected("bad_option", args, expected);
    }
}
