//! `noise.start_std` through the CLI: a run whose truth starts from a draw replays exactly
//! from its noise file (the draw is in it), and bad values are refused by `check`, `run` and
//! `montecarlo` alike (exit 2, the field and value named, nothing left behind).

mod cli_support;

use std::fs;

use cli_support::*;

const NOISE: &str = "[noise]\n";

fn seed_with(line: &str) -> String {
    let preset = recede::scenario::builtin_toml("seed").unwrap();
    assert!(preset.contains(NOISE));
    preset.replacen(NOISE, &format!("{NOISE}{line}\n"), 1)
}

#[test]
fn a_drawn_start_run_replays_exactly_from_its_noise_file() {
    let cwd = fresh_dir("start_replay");
    fs::write(
        cwd.join("drawn.toml"),
        seed_with("start_std = [0.1, 0.1, 0.1]"),
    )
    .unwrap();
    let run = |extra: &[&str], out: &str| {
        let mut args = vec![
            "run",
            "--scenario",
            "drawn.toml",
            "--no-plots",
            "--no-timing",
        ];
        args.extend(extra);
        args.extend(["--out", out]);
        success(&recede(&cwd, &args));
        cwd.join(out)
    };
    let original = run(&["--seed", "3"], "live");
    let noise = fs::read_to_string(original.join("noise.csv")).unwrap();
    let mut lines = noise.lines();
    assert_eq!(
        lines.next(),
        Some("step,dv,domega,dr,dalpha,start_px,start_py,start_theta,y0_dr,y0_dalpha")
    );
    let draw: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .skip(5)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(draw.len(), 5, "the start and the first measurement's noise");
    assert!(lines.all(|l| l.ends_with(",,,,,")));
    // steps.csv's first row holds the truth: the drawn start, not [0, 0, 0]; and the first
    // measurement as the estimator got it, the noise-free one plus the y0_ noise.
    let steps = fs::read_to_string(original.join("steps.csv")).unwrap();
    let header: Vec<&str> = steps.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = steps.lines().nth(1).unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let value = |name: &str| -> f64 { row[column(name)].parse().unwrap() };
    assert_eq!(value("truth_px"), draw[0]);
    assert_eq!(value("est_px"), 0.0);
    // The seed's start-up hands the estimator noise-free measurements while the truth is
    // known, y_0 among them: the draw is recorded, not applied.
    for name in ["range", "bearing"] {
        assert_eq!(
            value(&format!("{name}_meas")),
            value(&format!("{name}_clean")),
            "{name}"
        );
    }

    let file = original.join("noise.csv");
    let replay = run(&["--noise", file.to_str().unwrap()], "replay");
    for f in ["steps.csv", "noise.csv"] {
        assert_eq!(
            fs::read(original.join(f)).unwrap(),
            fs::read(replay.join(f)).unwrap(),
            "{f}"
        );
    }
    let other = run(&["--seed", "4"], "other");
    assert_ne!(
        fs::read(original.join("noise.csv"))
            .unwrap()
            .split(|b| *b == b'\n')
            .nth(1),
        fs::read(other.join("noise.csv"))
            .unwrap()
            .split(|b| *b == b'\n')
            .nth(1)
    );
}

#[test]
fn bad_start_stds_are_refused_by_every_command() {
    for (line, expected) in [
        (
            "start_std = [0.1, 0.1]",
            "noise.start_std: has 2 entries, expected 3 (one per state",
        ),
        (
            "start_std = [0.1, -0.2, 0.1]",
            "noise.start_std[1]: must not be negative, got -0.2",
        ),
        (
            "start_std = [0.1, 0.1, nan]",
            "noise.start_std[2]: must be a number, got nan",
        ),
        (
            "start_std = [inf, 0.1, 0.1]",
            "noise.start_std[0]: must be finite, got inf",
        ),
    ] {
        let cwd = fresh_dir("start_bad");
        let file = cwd.join("bad.toml");
        fs::write(&file, seed_with(line)).unwrap();
        refused_by_every_command(&cwd, &file, expected);
    }
}

#[test]
fn with_the_growing_start_up_the_first_measurement_carries_its_recorded_noise() {
    let cwd = fresh_dir("start_y0");
    let text = seed_with("start_std = [0.1, 0.1, 0.1]");
    assert!(text.contains("startup = \"seed\""));
    let text = text.replacen("startup = \"seed\"", "startup = \"growing\"", 1);
    fs::write(cwd.join("growing.toml"), text).unwrap();
    let args = [
        "run",
        "--scenario",
        "growing.toml",
        "--no-plots",
        "--no-timing",
        "--seed",
        "3",
        "--out",
        "live",
    ];
    success(&recede(&cwd, &args));
    let noise = fs::read_to_string(cwd.join("live/noise.csv")).unwrap();
    let draw: Vec<f64> = noise
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .skip(5)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(draw.len(), 5);
    let steps = fs::read_to_string(cwd.join("live/steps.csv")).unwrap();
    let header: Vec<&str> = steps.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = steps.lines().nth(1).unwrap().split(',').collect();
    let value = |name: &str| -> f64 {
        let c = header.iter().position(|h| *h == name).unwrap();
        row[c].parse().unwrap()
    };
    for (j, name) in ["range", "bearing"].iter().enumerate() {
        let clean = value(&format!("{name}_clean"));
        let used = value(&format!("{name}_meas"));
        assert_eq!(used, clean + draw[3 + j], "{name}");
        assert_ne!(used, clean, "{name}");
    }
    // And it replays exactly from the file.
    let file = cwd.join("live/noise.csv");
    let replay = [
        "run",
        "--scenario",
        "growing.toml",
        "--no-plots",
        "--no-timing",
        "--noise",
        file.to_str().unwrap(),
        "--out",
        "replay",
    ];
    success(&recede(&cwd, &replay));
    for f in ["steps.csv", "noise.csv"] {
        assert_eq!(
            fs::read(cwd.join("live").join(f)).unwrap(),
            fs::read(cwd.join("replay").join(f)).unwrap(),
            "{f}"
        );
    }
}
