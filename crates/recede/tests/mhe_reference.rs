//! The MHE forms beyond the seed's against CasADi + IPOPT (tol 1e-12), from
//! `reference/cases_mhe.py`: a dense arrival weight, additive process noise with a dense
//! weight and active bounds, and the pseudo-Huber loss with outliers. States, inputs and
//! objective must agree to 1e-6.

use nalgebra::SMatrix;
use recede::model::{
    Discretized, Integrator, Measurement, RangeBearing, Scalar, StepModel, Unicycle,
};
use recede::ocp::{Arrival, Bounds, Loss, MheProblem, Ocp};
use recede::solver::{Solver, SolverSettings};
use serde_json::Value;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/reference/mhe");

/// The exactly discretised 2A -> B reactor (k = 0.16, dt = 0.1).
struct Reactor;

impl StepModel<2, 0> for Reactor {
    fn step<S: Scalar>(&self, x: &[S; 2], _u: &[S; 0]) -> [S; 2] {
        let pa = x[0] / (x[0] * (2.0 * 0.16 * 0.1) + 1.0);
        [pa, x[1] + (x[0] - pa) * 0.5]
    }
}

/// The total pressure `pA + pB`.
struct Pressure;

impl Measurement<2> for Pressure {
    fn outputs(&self) -> usize {
        1
    }
    fn measure_into<S: Scalar>(&self, x: &[S; 2], y: &mut [S]) {
        y[0] = x[0] + x[1];
    }
}

fn load(name: &str) -> Value {
    let text = std::fs::read_to_string(format!("{DIR}/{name}.json")).expect("fixture");
    serde_json::from_str(&text).expect("json")
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::INFINITY)
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(num).collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vec_of).collect()
}

fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v[i])
}

fn mat<const N: usize>(v: &Value) -> SMatrix<f64, N, N> {
    let r = rows(v);
    SMatrix::from_fn(|i, j| r[i][j])
}

fn bounds<const N: usize>(lo: &Value, hi: &Value) -> Bounds<N> {
    // JSON null is an infinite bound; its sign comes from the side.
    let l: Vec<f64> = lo
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap_or(f64::NEG_INFINITY))
        .collect();
    Bounds::new(arr(&l), arr(&vec_of(hi)))
}

/// Fills the window, the arrival cost and the losses of `p` from case `d`.
fn fill<F, H, const NX: usize, const NU: usize, const NV: usize>(
    p: &mut MheProblem<F, H, NX, NU, NV>,
    d: &Value,
) where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    let y: Vec<f64> = rows(&d["measurements"]).concat();
    let masks: Vec<bool> = d["masks"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|m| m.as_array().unwrap().iter().map(|b| b.as_bool().unwrap()))
        .collect();
    let controls: Vec<[f64; NU]> = rows(&d["controls"]).iter().map(|u| arr(u)).collect();
    p.set_window(&y, &masks, &controls).unwrap();
    p.arrival_dense = Some(Arrival {
        mean: arr(&vec_of(&d["arrival"]["mean"])),
        weight: mat(&d["arrival"]["weight"]),
    });
    let losses: Vec<Loss> = d["losses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| match l.as_f64() {
            Some(delta) => Loss::PseudoHuber { delta },
            None => Loss::Quadratic,
        })
        .collect();
    p.set_losses(&losses).unwrap();
    p.state_bounds = bounds(&d["state_lower"], &d["state_upper"]);
    p.control_bounds = bounds(&d["control_lower"], &d["control_upper"]);
}

/// Solves `p` from the case's initial guess and compares with the IPOPT solution.
fn check<P: Ocp<NX, NV>, const NX: usize, const NV: usize>(p: &P, d: &Value) {
    let n = p.horizon();
    let mut solver = Solver::<NX, NV>::new(
        n,
        0,
        SolverSettings {
            tolerance: 1e-10,
            ..SolverSettings::default()
        },
    )
    .unwrap();
    let xs = rows(&d["initial_guess"]["states"]);
    let vs = rows(&d["initial_guess"]["controls"]);
    solver.initialize_constant(p, arr(&xs[0]), [0.0; NV]);
    let it = solver.iterate_mut();
    for (k, x) in xs.iter().enumerate() {
        it.set_state(k, arr(x));
    }
    for (k, v) in vs.iter().enumerate() {
        it.set_control(k, arr(v));
    }
    let info = solver.solve(p);
    assert!(info.status.is_usable(), "{}: {:?}", d["name"], info.status);
    let sol = &d["solution"];
    let mut worst: f64 = 0.0;
    for (k, x) in rows(&sol["states"]).iter().enumerate() {
        let got = solver.iterate().state(k);
        for i in 0..NX {
            worst = worst.max((got[i] - x[i]).abs());
        }
    }
    for (k, v) in rows(&sol["controls"]).iter().enumerate() {
        let got = solver.iterate().control(k);
        for i in 0..NV {
            worst = worst.max((got[i] - v[i]).abs() / (1.0 + v[i].abs()));
        }
    }
    let f = num(&sol["objective"]);
    let rel = (info.objective - f).abs() / (1.0 + f.abs());
    eprintln!(
        "{}: {} iterations, max diff {worst:.1e}, objective rel diff {rel:.1e}",
        d["name"], info.iterations
    );
    assert!(worst < 1e-6, "{}: max diff {worst:e}", d["name"]);
    assert!(
        rel < 1e-6,
        "{}: objective {} vs {f}",
        d["name"],
        info.objective
    );
}

fn unicycle(d: &Value) -> MheProblem<Discretized<Unicycle>, RangeBearing, 3, 2> {
    let model = Discretized::new(Unicycle, num(&d["dt"]), Integrator::Euler);
    let w = mat::<2>(&d["input_weight"]);
    let mut p = MheProblem::new(
        model,
        RangeBearing::default(),
        &vec_of(&d["measurement_weight"]),
        [w[(0, 0)], w[(1, 1)]],
    )
    .unwrap();
    fill(&mut p, d);
    p
}

#[test]
fn dense_arrival_matches_ipopt() {
    let d = load("mhe_dense_arrival");
    check(&unicycle(&d), &d);
}

#[test]
fn pseudo_huber_matches_ipopt() {
    let d = load("mhe_huber");
    check(&unicycle(&d), &d);
}

#[test]
fn additive_process_noise_with_bounds_matches_ipopt() {
    let d = load("mhe_additive");
    let mut p = MheProblem::new_additive(
        Reactor,
        Pressure,
        &vec_of(&d["measurement_weight"]),
        mat(&d["input_weight"]),
    )
    .unwrap();
    fill(&mut p, &d);
    check(&p, &d);
}
