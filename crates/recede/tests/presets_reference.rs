//! The presets beyond the seed against CasADi + IPOPT (`reference/cases_presets.py`, files in
//! `tests/data/reference/presets/`): for `car`, `landmarks`, `dynamic` and `pendulum`
//!
//! - the closed loop replayed with the recorded noise follows IPOPT's loop to 1e-6 at every
//!   step of the whole loop (truth, estimate, commanded control), every solve converged
//!   (for `pendulum` the first plan too: the reference pins its nonconvex first MPC to one
//!   local optimum, see `OVERRIDES` in the script);
//! - a few of the loop's MHE windows (the first, the first that slides, one later), each
//!   rebuilt as an `MheProblem` of the preset's model and sensors and solved from IPOPT's
//!   initial guess, reach IPOPT's optimum to 1e-6.

#[path = "common/replay.rs"]
mod replay;

use recede::model::StepModel;
use recede::noise::NoiseSource;
use recede::ocp::{Bounds, MheProblem};
use recede::scenario::build::{sensors, visit_model, ModelVisitor};
use recede::scenario::{build, run, Scenario};
use recede::sim::SimError;
use recede::solver::{HessianMode, SolveStatus, Solver, SolverSettings};
use replay::{assert_replay, data_dir, read_json, tight_settings, LoopReference};
use serde::Deserialize;

#[derive(Deserialize)]
struct Arrival {
    mean: Vec<f64>,
    weight: Vec<f64>,
}

#[derive(Deserialize)]
struct Trajectory {
    states: Vec<Vec<f64>>,
    controls: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct Solution {
    states: Vec<Vec<f64>>,
    controls: Vec<Vec<f64>>,
    objective: f64,
}

/// One MHE window of the IPOPT loop, with its problem data.
#[derive(Deserialize)]
struct Window {
    step: usize,
    measurements: Vec<Vec<f64>>,
    masks: Vec<Vec<bool>>,
    controls: Vec<Vec<f64>>,
    arrival: Option<Arrival>,
    initial_guess: Trajectory,
    solution: Solution,
}

#[derive(Deserialize)]
struct PresetFile {
    name: String,
    kind: String,
    reached_goal: bool,
    mhe_windows: Vec<Window>,
    /// IPOPT's first plan where the reference pins the first MPC's local optimum
    /// (`pendulum`: see `OVERRIDES` in the script).
    first_plan: Option<Trajectory>,
}

fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    v.try_into().expect("a vector of the model's dimension")
}

/// The preset as the reference ran it: its built-in file with the recorded start.
fn scenario(name: &str, reference: &LoopReference) -> Scenario {
    let mut s = Scenario::builtin(name).unwrap();
    s.start = reference.start.clone();
    s.validate().unwrap();
    s
}

fn closed_loop(name: &str) {
    let path = data_dir().join("presets").join(format!("{name}.json"));
    let reference: LoopReference = read_json(&path);
    let file: PresetFile = read_json(&path);
    assert_eq!(
        (file.name.as_str(), file.kind.as_str()),
        (name, "preset_closed_loop")
    );
    assert!(
        file.reached_goal,
        "{name}: the reference loop reaches the goal"
    );
    let s = scenario(name, &reference);
    let settings = tight_settings();
    let channels = build(&s, &settings).unwrap().noise_channels();
    let noise_path = data_dir().join("presets").join(&reference.noise_file);
    let mut noise = NoiseSource::replay_file(noise_path, &channels).unwrap();
    let out = run(&s, &mut noise, &settings).unwrap();
    if let Some(plan) = &file.first_plan {
        // The cold first plan of a nonconvex MPC: the reference's is IPOPT's KKT point
        // reached from (rounded) recede's, so recede's must be that point.
        let ours = &out.steps[0].predicted;
        assert_eq!(ours.len(), plan.states.len(), "{name}: first plan length");
        for (k, (a, b)) in ours.iter().zip(&plan.states).enumerate() {
            for (x, y) in a.iter().zip(b) {
                assert!(
                    (x - y).abs() < 1e-6,
                    "{name}: first plan stage {k}: {a:?} vs IPOPT {b:?}"
                );
            }
        }
    }
    let worst = assert_replay(name, &reference, &out, 1e-6);
    assert!(out.summary.reached_goal, "{name}: {:?}", out.summary);
    eprintln!(
        "{name}: {} steps, worst deviation from IPOPT {worst:.1e}",
        out.steps.len()
    );
}

/// Solves one window with the preset's model (monomorphised by [`visit_model`]).
struct SolveWindow<'a> {
    scenario: &'a Scenario,
    window: &'a Window,
}

impl ModelVisitor for SolveWindow<'_> {
    /// The worst deviation from IPOPT's states and controls, and the objective's.
    type Output = (f64, f64);

    fn visit<F, const NX: usize, const NU: usize>(self, model: F) -> Result<(f64, f64), SimError>
    where
        F: StepModel<NX, NU> + Clone + Send + 'static,
    {
        let (s, w) = (self.scenario, self.window);
        let e = &s.estimator;
        let mut ocp = MheProblem::new(
            model,
            sensors(s),
            &s.measurement_weight(),
            arr(&s.control_noise_weight()),
        )
        .unwrap();
        let controls: Vec<[f64; NU]> = w.controls.iter().map(|u| arr(u)).collect();
        ocp.set_window(&w.measurements.concat(), &w.masks.concat(), &controls)
            .unwrap();
        ocp.arrival = w.arrival.as_ref().map(|a| (arr(&a.mean), arr(&a.weight)));
        ocp.state_bounds = Bounds::new(arr(&e.state_lower), arr(&e.state_upper));
        ocp.control_bounds = Bounds::new(arr(&e.control_lower), arr(&e.control_upper));
        let settings = SolverSettings {
            tolerance: 1e-10,
            max_iterations: 500,
            hessian: HessianMode::Exact,
            ..SolverSettings::default()
        };
        let n = controls.len();
        let mut solver = Solver::<NX, NU>::new(n, 0, settings).unwrap();
        solver.initialize_constant(&ocp, arr(&w.initial_guess.states[0]), [0.0; NU]);
        for (k, x) in w.initial_guess.states.iter().enumerate() {
            solver.iterate_mut().set_state(k, arr(x));
        }
        for (k, u) in w.initial_guess.controls.iter().enumerate() {
            solver.iterate_mut().set_control(k, arr(u));
        }
        let info = solver.solve(&ocp);
        // As in the loop's replay: converged, or stopped at the round-off floor of the
        // 1/std^2 weights (up to 1e6) with a usable point; the comparison below decides.
        assert!(
            matches!(
                info.status,
                SolveStatus::Converged | SolveStatus::Acceptable
            ),
            "{info:?}"
        );
        if info.status == SolveStatus::Acceptable {
            eprintln!("window of step {}: {info:?}", w.step);
        }
        let it = solver.iterate();
        let mut worst = 0.0_f64;
        for (ours, theirs) in it.states().zip(&w.solution.states) {
            for (a, b) in ours.iter().zip(theirs) {
                worst = worst.max((a - b).abs());
            }
        }
        for (ours, theirs) in it.controls().zip(&w.solution.controls) {
            for (a, b) in ours.iter().zip(theirs) {
                worst = worst.max((a - b).abs());
            }
        }
        let objective =
            (info.objective - w.solution.objective).abs() / w.solution.objective.abs().max(1.0);
        Ok((worst, objective))
    }
}

fn mhe_windows(name: &str) {
    let path = data_dir().join("presets").join(format!("{name}.json"));
    let reference: LoopReference = read_json(&path);
    let file: PresetFile = read_json(&path);
    let s = scenario(name, &reference);
    assert!(file.mhe_windows.len() >= 3, "{name}: windows in the file");
    for w in &file.mhe_windows {
        let (worst, objective) = visit_model(
            &s,
            SolveWindow {
                scenario: &s,
                window: w,
            },
        )
        .unwrap();
        assert!(
            worst < 1e-6 && objective < 1e-6,
            "{name}: MHE window of step {} ({} controls): max diff {worst:e}, objective rel diff {objective:e}",
            w.step,
            w.controls.len()
        );
        eprintln!(
            "{name}: MHE window of step {} ({} controls): max diff {worst:.1e}",
            w.step,
            w.controls.len()
        );
    }
}

macro_rules! presets {
    ($($name:ident),* $(,)?) => {
        mod closed_loop {
            $(
                #[test]
                fn $name() {
                    super::closed_loop(stringify!($name));
                }
            )*
        }
        mod mhe_windows {
            $(
                #[test]
                fn $name() {
                    super::mhe_windows(stringify!($name));
                }
            )*
        }
    };
}

presets!(car, landmarks, dynamic, pendulum);

/// Every file in the presets folder is covered by a test above.
#[test]
fn every_preset_file_is_tested() {
    let tested = ["car", "landmarks", "dynamic", "pendulum"];
    for entry in std::fs::read_dir(data_dir().join("presets")).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let stem = name
            .strip_suffix(".json")
            .or_else(|| name.strip_suffix("_noise.csv"))
            .unwrap_or(&name);
        assert!(tested.contains(&stem), "reference file {name} has no test");
    }
}
