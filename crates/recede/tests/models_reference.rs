//! The built-in bicycle and dynamic-unicycle models against CasADi + IPOPT: every case in
//! `tests/data/reference/models/` (written by `reference/cases_models.py` through
//! `reference/generate.py`) is rebuilt as a `TrackingOcp` and solved from IPOPT's initial
//! guess; states, controls and objective must agree to 1e-6 and the solve must converge.

use recede::model::{Bicycle, Discretized, Dynamics, Integrator, UnicycleDynamic};
use recede::ocp::{Bounds, TrackingOcp};
use recede::solver::{HessianMode, SolveStatus, Solver, SolverSettings};
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Deserialize)]
struct Guess {
    states: Vec<Vec<f64>>,
    controls: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct Solution {
    states: Vec<Vec<f64>>,
    controls: Vec<Vec<f64>>,
    objective: f64,
    status: String,
}

#[derive(Deserialize)]
struct ModelSpec {
    kind: String,
    wheelbase: Option<f64>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    kind: String,
    model: ModelSpec,
    angles: Vec<bool>,
    integrator: Integrator,
    dt: f64,
    horizon: usize,
    x0: Vec<f64>,
    state_ref: Vec<Vec<f64>>,
    control_ref: Vec<Vec<f64>>,
    q: Vec<f64>,
    r: Vec<f64>,
    q_terminal: Vec<f64>,
    state_lower: Vec<Option<f64>>,
    state_upper: Vec<Option<f64>>,
    control_lower: Vec<Option<f64>>,
    control_upper: Vec<Option<f64>>,
    initial_guess: Guess,
    solution: Solution,
}

fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    v.try_into().expect("vector of the model's dimension")
}

fn bounds<const N: usize>(lo: &[Option<f64>], hi: &[Option<f64>]) -> Bounds<N> {
    Bounds::new(
        std::array::from_fn(|i| lo[i].unwrap_or(f64::NEG_INFINITY)),
        std::array::from_fn(|i| hi[i].unwrap_or(f64::INFINITY)),
    )
}

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/reference/models")
}

fn load(name: &str) -> Case {
    let path = data_dir().join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let case: Case =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(case.name, name);
    assert_eq!(case.kind, "model_mpc");
    assert_eq!(case.solution.status, "Solve_Succeeded");
    case
}

/// Builds the case's `TrackingOcp` over `model`, solves it from IPOPT's initial guess with
/// the exact Hessian and compares.
fn check<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(case: &Case, model: M) {
    assert_eq!(
        model.angle_states().to_vec(),
        case.angles,
        "{}: angle flags",
        case.name
    );
    let n = case.horizon;
    let mut ocp = TrackingOcp::new(
        Discretized::new(model, case.dt, case.integrator),
        n,
        arr(&case.state_ref[0]),
        arr(&case.control_ref[0]),
        arr(&case.q),
        arr(&case.r),
    );
    ocp.state_ref = case.state_ref.iter().map(|x| arr(x)).collect();
    ocp.control_ref = case.control_ref.iter().map(|u| arr(u)).collect();
    ocp.terminal_weight = arr(&case.q_terminal);
    ocp.initial_state = arr(&case.x0);
    ocp.state_bounds = bounds(&case.state_lower, &case.state_upper);
    ocp.control_bounds = bounds(&case.control_lower, &case.control_upper);
    let settings = SolverSettings {
        tolerance: 1e-10,
        max_iterations: 500,
        hessian: HessianMode::Exact,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<NX, NU>::new(n, 0, settings).unwrap();
    solver.initialize_constant(&ocp, arr(&case.initial_guess.states[0]), [0.0; NU]);
    for (k, x) in case.initial_guess.states.iter().enumerate() {
        solver.iterate_mut().set_state(k, arr(x));
    }
    for (k, u) in case.initial_guess.controls.iter().enumerate() {
        solver.iterate_mut().set_control(k, arr(u));
    }
    let info = solver.solve(&ocp);
    assert_eq!(
        info.status,
        SolveStatus::Converged,
        "{}: {info:?}",
        case.name
    );
    let it = solver.iterate();
    let mut worst = 0.0_f64;
    for (k, (ours, theirs)) in it.states().zip(&case.solution.states).enumerate() {
        for i in 0..NX {
            let d = (ours[i] - theirs[i]).abs();
            worst = worst.max(d);
            assert!(
                d <= 1e-6,
                "{}: x[{k}][{i}] = {} vs IPOPT {} (objective {} vs {}, {} iterations)",
                case.name,
                ours[i],
                theirs[i],
                info.objective,
                case.solution.objective,
                info.iterations
            );
        }
    }
    assert_eq!(it.states().count(), case.solution.states.len());
    for (k, (ours, theirs)) in it.controls().zip(&case.solution.controls).enumerate() {
        for i in 0..NU {
            let d = (ours[i] - theirs[i]).abs();
            worst = worst.max(d);
            assert!(
                d <= 1e-6,
                "{}: u[{k}][{i}] = {} vs IPOPT {}",
                case.name,
                ours[i],
                theirs[i]
            );
        }
    }
    assert_eq!(it.controls().count(), case.solution.controls.len());
    let rel =
        (info.objective - case.solution.objective).abs() / case.solution.objective.abs().max(1.0);
    assert!(
        rel <= 1e-6,
        "{}: objective {} vs IPOPT {}",
        case.name,
        info.objective,
        case.solution.objective
    );
    eprintln!(
        "{}: {} iterations, max diff {worst:.1e}, objective rel diff {rel:.1e}",
        case.name, info.iterations
    );
}

fn run(name: &str) {
    let case = load(name);
    match case.model.kind.as_str() {
        "bicycle" => check(&case, Bicycle::new(case.model.wheelbase.unwrap())),
        "unicycle_dynamic" => check(&case, UnicycleDynamic),
        other => panic!("{name}: unknown model {other}"),
    }
}

const CASES: [&str; 4] = [
    "bicycle_park",
    "bicycle_park_rk4",
    "unicycle_dynamic_goal",
    "unicycle_dynamic_rk4",
];

#[test]
fn bicycle_park() {
    run(CASES[0]);
}

#[test]
fn bicycle_park_rk4() {
    run(CASES[1]);
}

#[test]
fn unicycle_dynamic_goal() {
    run(CASES[2]);
}

#[test]
fn unicycle_dynamic_rk4() {
    run(CASES[3]);
}

/// Every file in the folder is covered by a test above.
#[test]
fn every_model_reference_file_is_tested() {
    let mut found = 0;
    for entry in std::fs::read_dir(data_dir()).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if let Some(stem) = name.strip_suffix(".json") {
            assert!(CASES.contains(&stem), "reference file {name} has no test");
            found += 1;
        }
    }
    assert_eq!(found, CASES.len());
}
