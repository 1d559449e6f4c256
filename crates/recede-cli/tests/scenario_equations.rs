//! Scenarios whose model and sensor are written as equations, through the whole CLI.

mod cli_support;

use cli_support::{bad_input, fresh_dir, recede, success};
use std::fs;

/// The seed's unicycle as an equation table.
const UNICYCLE: &str = r#"
[model]
kind = "equations"
states = ["px", "py", "theta"]
controls = ["v", "omega"]
rhs = ["v*cos(theta)", "v*sin(theta)", "omega"]
angles = ["theta"]
pose = { x = "px", y = "py", heading = "theta" }
"#;

/// `text` with `table` inserted before its `[reference]` table.
fn with_table(text: &str, table: &str) -> String {
    text.replacen("[reference]", &format!("{table}\n[reference]"), 1)
}

fn steps(path: &std::path::Path) -> (String, Vec<Vec<f64>>) {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn the_equation_unicycle_reproduces_the_built_in_one() {
    let cwd = fresh_dir("equations_unicycle");
    let seed = recede::scenario::builtin_toml("workshop").unwrap();
    fs::write(cwd.join("eq.toml"), with_table(seed, UNICYCLE)).unwrap();
    for (scenario, out) in [("workshop", "builtin"), ("eq.toml", "equations")] {
        success(&recede(
            &cwd,
            &[
                "run",
                "--scenario",
                scenario,
                "--no-plots",
                "--no-timing",
                "--out",
                out,
            ],
        ));
    }
    let (h_builtin, builtin) = steps(&cwd.join("builtin/steps.csv"));
    let (h_eq, eq) = steps(&cwd.join("equations/steps.csv"));
    assert_eq!(h_builtin, h_eq);
    assert_eq!(builtin.len(), eq.len(), "different numbers of steps");
    assert!(builtin.len() > 10);
    let names: Vec<&str> = h_builtin.split(',').collect();
    let mut worst = 0.0_f64;
    for (a, b) in builtin.iter().zip(&eq) {
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            // Wall-clock and iteration-count columns aside, every number agrees.
            if names[k].contains("time") || names[k].contains("iter") {
                continue;
            }
            if x.is_nan() && y.is_nan() {
                continue;
            }
            let d = (x - y).abs();
            worst = worst.max(d);
            assert!(d <= 1e-9, "{}: {x} vs {y}", names[k]);
        }
    }
    eprintln!("largest difference: {worst:e}");
}

#[test]
fn an_unknown_symbol_names_the_field_the_equation_and_the_column() {
    let cwd = fresh_dir("equations_unknown_symbol");
    let seed = recede::scenario::builtin_toml("workshop").unwrap();
    let text = with_table(
        seed,
        &UNICYCLE.replace("\"omega\"]\nangles", "\"omega/L\"]\nangles"),
    );
    fs::write(cwd.join("bad.toml"), text).unwrap();
    let err = bad_input(&recede(
        &cwd,
        &["run", "--scenario", "bad.toml", "--no-plots"],
    ));
    assert!(
        err.contains("model.rhs[2] (\"omega/L\"), column 7: unknown symbol 'L'"),
        "{err}"
    );
}

#[test]
fn discrete_equations_are_refused_with_a_reason() {
    let cwd = fresh_dir("equations_next");
    let seed = recede::scenario::builtin_toml("workshop").unwrap();
    let text = with_table(seed, &UNICYCLE.replace("rhs =", "next ="));
    fs::write(cwd.join("next.toml"), text).unwrap();
    let err = bad_input(&recede(
        &cwd,
        &["run", "--scenario", "next.toml", "--no-plots"],
    ));
    assert!(
        err.contains("model.next: discrete equation models are not supported"),
        "{err}"
    );
}

#[test]
fn a_model_beyond_the_table_is_refused_naming_the_limit() {
    let cwd = fresh_dir("equations_too_big");
    let seed = recede::scenario::builtin_toml("workshop").unwrap();
    let states: Vec<String> = (0..9).map(|i| format!("\"s{i}\"")).collect();
    let table = format!(
        "[model]\nkind = \"equations\"\nstates = [{}]\ncontrols = [\"u\"]\nrhs = [{}]\n",
        states.join(", "),
        ["\"u\""; 9].join(", ")
    );
    fs::write(cwd.join("big.toml"), with_table(seed, &table)).unwrap();
    let err = bad_input(&recede(
        &cwd,
        &["run", "--scenario", "big.toml", "--no-plots"],
    ));
    assert!(
        err.contains("model.states: an equation model has 1 to 8 states, got 9"),
        "{err}"
    );
}
