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

/// Runs `preset` and the scenario file `file` in `cwd` and checks that their `steps.csv`
/// agree to 1e-9 in every column but wall-clock times and iteration counts.
fn assert_same_run(cwd: &std::path::Path, preset: &str, file: &str) {
    for (scenario, out) in [(preset, "builtin"), (file, "equations")] {
        success(&recede(
            cwd,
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
    eprintln!("{file} vs {preset}: largest difference {worst:e}");
}

#[test]
fn the_equation_unicycle_reproduces_the_built_in_one() {
    let cwd = fresh_dir("equations_unicycle");
    let seed = recede::scenario::builtin_toml("workshop").unwrap();
    fs::write(cwd.join("eq.toml"), with_table(seed, UNICYCLE)).unwrap();
    assert_same_run(&cwd, "workshop", "eq.toml");
}

/// The shipped `docs/scenarios/NAME`.
fn docs_scenario(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs/scenarios")
        .join(name)
}

#[test]
fn an_equation_range_bearing_sensor_reproduces_the_built_in_one() {
    // Range and bearing to three beacons written as equations (the MHE's derivatives from
    // the output program: per-output gradients, one weighted Hessian sweep) against the
    // built-in sensor's hand-written derivatives, same beacons, same noise.
    let cwd = fresh_dir("equations_range_bearing");
    for file in ["landmarks-offset.toml", "landmarks-equations.toml"] {
        fs::copy(docs_scenario(file), cwd.join(file)).unwrap();
    }
    assert_same_run(
        &cwd,
        "./landmarks-offset.toml",
        "./landmarks-equations.toml",
    );
}

/// The shipped `docs/scenarios/unicycle-discrete.toml`.
fn discrete_file() -> std::path::PathBuf {
    docs_scenario("unicycle-discrete.toml")
}

#[test]
fn the_unicycle_as_a_discrete_map_reproduces_the_seed() {
    let cwd = fresh_dir("equations_discrete_seed");
    fs::copy(discrete_file(), cwd.join("discrete.toml")).unwrap();
    // The seed runs the built-in unicycle with the Euler rule; the file writes that rule
    // as next = [...] equations with dt as a parameter.
    assert_same_run(&cwd, "seed", "discrete.toml");
}

/// The workshop with the unicycle's Euler map over its dt = 0.2 as `next` equations.
const UNICYCLE_MAP: &str = r#"
[model]
kind = "equations"
states = ["px", "py", "theta"]
controls = ["v", "omega"]
parameters = { dt = 0.2 }
next = ["px + v*cos(theta)*dt", "py + v*sin(theta)*dt", "theta + omega*dt"]
angles = ["theta"]
pose = { x = "px", y = "py", heading = "theta" }
"#;

/// Runs `recede run` on the workshop with `table` as its model and returns the error.
fn refused(name: &str, table: &str, edit: impl Fn(String) -> String) -> String {
    let cwd = fresh_dir(name);
    let seed = recede::scenario::builtin_toml("workshop").unwrap();
    fs::write(cwd.join("bad.toml"), edit(with_table(seed, table))).unwrap();
    bad_input(&recede(
        &cwd,
        &["run", "--scenario", "bad.toml", "--no-plots"],
    ))
}

#[test]
fn bad_discrete_equations_name_the_field_the_equation_and_the_column() {
    let same = |t: String| t;
    // The map with the workshop's own numbers runs (the cases below differ by one edit).
    let cwd = fresh_dir("equations_next_ok");
    let seed = recede::scenario::builtin_toml("workshop").unwrap();
    fs::write(cwd.join("ok.toml"), with_table(seed, UNICYCLE_MAP)).unwrap();
    success(&recede(
        &cwd,
        &[
            "run",
            "--scenario",
            "ok.toml",
            "--no-plots",
            "--no-timing",
            "--out",
            "ok",
        ],
    ));

    let two = UNICYCLE_MAP.replace(", \"theta + omega*dt\"]", "]");
    let err = refused("equations_next_count", &two, same);
    assert!(
        err.contains("model.next: 3 states but 2 next equations"),
        "{err}"
    );
    let typo = UNICYCLE_MAP.replace("theta + omega*dt", "theta + omegaa*dt");
    let err = refused("equations_next_symbol", &typo, same);
    assert!(
        err.contains("model.next[2] (\"theta + omegaa*dt\"), column 9: unknown symbol 'omegaa'"),
        "{err}"
    );
    let both = UNICYCLE_MAP.replace("next =", "rhs = [\"v\", \"v\", \"omega\"]\nnext =");
    let err = refused("equations_next_and_rhs", &both, same);
    assert!(
        err.contains("model.next: give either rhs (continuous) or next (discrete), not both"),
        "{err}"
    );
    let rk4 = |t: String| t.replacen("integrator = \"euler\"", "integrator = \"rk4\"", 1);
    let err = refused("equations_next_rk4", UNICYCLE_MAP, rk4);
    assert!(
        err.contains("integrator: is \"rk4\" but the model is discrete"),
        "{err}"
    );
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
