//! Regression tests of issue 11's result classes: a Monte Carlo whose runs fail is not a
//! success (defect 4), a zero-step run is reported as one (defect 5), and no plotted value
//! can hang the figures (defect 6).

mod cli_support;
mod report_support;

use std::fs;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use cli_support::{describe, fresh_dir, recede, success, BIN};
use recede_cli::report;

/// Runs `recede ARGS` in `cwd`, killing it (and failing) after `limit`: a hang fails the
/// test instead of hanging it.
fn recede_within(cwd: &std::path::Path, args: &[&str], limit: Duration) -> std::process::Output {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "recede {args:?} did not finish in {limit:?}: {}",
                describe(&out)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn seed_toml_with(cwd: &std::path::Path, name: &str, edit: impl Fn(&str) -> String) -> String {
    let text = success(&recede(cwd, &["scenario", "show", "seed"]));
    let file = format!("{name}.toml");
    fs::write(cwd.join(&file), edit(&text)).unwrap();
    file
}

fn replace_line(text: &str, key: &str, line: &str) -> String {
    let mut done = false;
    text.lines()
        .map(|l| {
            if !done && l.starts_with(key) {
                done = true;
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

#[test]
fn a_montecarlo_whose_runs_fail_is_not_a_success() {
    let cwd = fresh_dir("robust_mc_failed");
    // An EKF prior of 1e200 overflows to an infinite variance inside every run (issue 11,
    // defect 3). Whether validation refuses it up front (exit 2) or every run fails (exit
    // 1), a table of zeros with exit 0 is wrong.
    let file = seed_toml_with(&cwd, "ekf", |t| {
        let t = replace_line(t, "kind = \"mhe\"", "kind = \"ekf\"");
        replace_line(&t, "prior_std", "prior_std = [1e200, 0.1, 0.1]")
    });
    let out = recede(&cwd, &["montecarlo", "-s", &file, "-n", "3", "--out", "mc"]);
    let code = out.status.code();
    assert_ne!(code, Some(0), "{}", describe(&out));
    if code == Some(1) {
        let table = String::from_utf8_lossy(&out.stdout);
        assert!(table.contains("FAILED: 3 of 3 runs"), "{table}");
        assert!(table.contains("3 x "), "the reason is counted: {table}");
        assert!(table.contains("no run finished"), "{table}");
        assert!(
            !table.contains("final truth-goal distance"),
            "no zeros: {table}"
        );
        let summary = fs::read_to_string(cwd.join("mc/summary.json")).unwrap();
        let json: serde_json::Value = serde_json::from_str(&summary).unwrap();
        assert_eq!(json["errors"], 3);
        assert_eq!(json["finished"], 0);
        assert_eq!(json["failures"][0]["runs"], 3);
        assert!(json["final_truth_distance"]["mean"].is_null(), "{summary}");
    } else {
        assert_eq!(code, Some(2), "{}", describe(&out));
    }
}

#[test]
fn montecarlo_help_documents_the_exit_codes() {
    let cwd = fresh_dir("robust_mc_help");
    let help = success(&recede(&cwd, &["montecarlo", "--help"]));
    assert!(help.contains("Exit codes:"), "{help}");
    assert!(help.contains("at least one run failed"), "{help}");
}

#[test]
fn a_zero_step_run_is_a_success_with_a_report() {
    let cwd = fresh_dir("robust_zero_steps");
    let file = seed_toml_with(&cwd, "zero", |t| {
        replace_line(t, "start =", "start = [3.5, 3.5, 0.0]")
    });
    let out = recede(&cwd, &["run", "-s", &file, "--out", "z"]);
    success(&out);
    for f in [
        "path.png",
        "states.svg",
        "animation.gif",
        "index.html",
        "summary.json",
    ] {
        assert!(cwd.join("z").join(f).is_file(), "{f} missing");
    }
    let page = fs::read_to_string(cwd.join("z/index.html")).unwrap();
    assert!(page.contains("No steps: the start is already within the goal tolerance"));
    let svg = fs::read_to_string(cwd.join("z/path.svg")).unwrap();
    assert!(svg.contains("No steps"), "the figure says so");
    let mc = recede(&cwd, &["montecarlo", "-s", &file, "-n", "2", "--out", "mc"]);
    let table = success(&mc);
    assert!(table.contains("reached the goal: 2 of 2"), "{table}");
}

#[test]
fn figures_of_values_near_the_float_limits_finish() {
    let cwd = fresh_dir("robust_huge_values");
    let limit = Duration::from_secs(180);
    let huge_noise = seed_toml_with(&cwd, "noise", |t| {
        replace_line(t, "sensor_std", "sensor_std = [1e308, 0.02]")
    });
    let obstacles = seed_toml_with(&cwd, "obstacles", |t| {
        format!(
            "{t}\n[[obstacles]]\nx = 1e308\ny = 0.0\ndiameter = 0.5\n\n\
             [[obstacles]]\nx = -1e308\ny = 1.0\ndiameter = 0.5\n"
        )
    });
    for (file, out) in [(&huge_noise, "a"), (&obstacles, "b")] {
        let o = recede_within(&cwd, &["run", "-s", file, "--out", out], limit);
        // Validation may refuse such magnitudes (exit 2); what must never happen is a hang
        // or a crash.
        assert!(matches!(o.status.code(), Some(0 | 2)), "{}", describe(&o));
    }
    // A replayed noise file of ±1e308.
    let mut noise = String::from("step,dv,domega,dr,dalpha\n");
    for k in 0..400 {
        let s = if k % 2 == 0 { "1e308" } else { "-1e308" };
        noise.push_str(&format!("{k},0,0,{s},{s}\n"));
    }
    fs::write(cwd.join("huge.csv"), noise).unwrap();
    let o = recede_within(&cwd, &["run", "--noise", "huge.csv", "--out", "c"], limit);
    assert!(matches!(o.status.code(), Some(0..=2)), "{}", describe(&o));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("internal error"));
}

#[test]
fn the_report_draws_records_near_the_float_limits_in_bounded_time() {
    // Straight through the library, whatever validation lets in.
    let mut steps = report_support::arc_run(60, [0.0, 0.0]);
    for (k, s) in steps.iter_mut().enumerate() {
        let big = if k % 2 == 0 { f64::MAX } else { -1e308 };
        s.measurement[0] = big;
        s.estimate[0] = big;
        s.truth[1] = -big;
        s.control_commanded[0] = big;
        for p in &mut s.predicted {
            p[0] = big;
        }
    }
    let mut ctx = report_support::context();
    ctx.obstacles.push(report::Obstacle {
        x: 1e308,
        y: -1e308,
        diameter: 1e308,
    });
    let summary = report_support::summary(&steps);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(report::render_report(&ctx, &steps, &summary).map(|a| a.len()));
    });
    match rx.recv_timeout(Duration::from_secs(300)) {
        Ok(Ok(n)) => assert!(n > 10),
        Ok(Err(e)) => panic!("the report failed: {e}"),
        Err(_) => panic!("the report did not finish in 300 s: a plotted value hangs it"),
    }
}
