//! The MHE forms beyond the seed's against CasADi + IPOPT (tol 1e-12), from
//! `reference/cases_mhe.py`: a dense arrival weight, additive process noise with a dense
//! weight and active bounds, and the pseudo-Huber loss with outliers. States, inputs and
//! objective must agree to 1e-6. Last, the smoothing update of the arrival cost over one
//! slide of a running [`recede::mhe::Mhe`]: the prior it carries to the next window and that
//! window's solution against the reference's dense computation and IPOPT.

use nalgebra::SMatrix;
use recede::mhe::{ArrivalCost, Mhe};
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

/// The largest entry-wise difference of two row lists, relative to `1 + |reference|`.
fn worst_rel(got: &[Vec<f64>], want: &[Vec<f64>]) -> f64 {
    got.iter()
        .zip(want)
        .flat_map(|(g, w)| {
            g.iter()
                .zip(w)
                .map(|(a, b)| (a - b).abs() / (1.0 + b.abs()))
        })
        .fold(0.0, f64::max)
}

#[test]
fn smoothing_arrival_over_one_slide_matches_the_dense_reference_and_ipopt() {
    let d = load("mhe_smoothing");
    let model = Discretized::new(Unicycle, num(&d["dt"]), Integrator::Euler);
    let w = mat::<2>(&d["input_weight"]);
    let problem = MheProblem::new(
        model,
        RangeBearing::default(),
        &vec_of(&d["measurement_weight"]),
        [w[(0, 0)], w[(1, 1)]],
    )
    .unwrap();
    let y = rows(&d["measurements"]);
    let u = rows(&d["controls"]);
    let window = y.len() - 2;
    let mean: [f64; 3] = arr(&vec_of(&d["arrival"]["mean"]));
    let settings = SolverSettings {
        tolerance: 1e-10,
        ..SolverSettings::default()
    };
    let mut mhe: Mhe<Unicycle, RangeBearing, 3, 2> =
        Mhe::new(problem, window, mean, settings).unwrap();
    mhe.set_arrival_cost(ArrivalCost::Smoothing {
        mean,
        covariance: mat(&d["arrival"]["covariance"]),
    })
    .unwrap();
    // The first full window, solved once: no slide yet, the problem is the given prior plus
    // y_0..y_10.
    mhe.push_first(&y[0]).unwrap();
    for k in 0..window {
        mhe.push(arr(&u[k]), &y[k + 1]).unwrap();
    }
    let first = mhe.solve(None);
    assert!(!first.fallback, "{:?}", first.info.status);
    let traj: Vec<Vec<f64>> = mhe.trajectory().iter().map(|x| x.to_vec()).collect();
    let e1 = worst_rel(&traj, &rows(&d["first"]["states"]));
    assert!(e1 < 1e-7, "first window: max diff {e1:e}");

    // One more measurement: the window slides, and the smoothing prior moves to x_1.
    mhe.push(arr(&u[window]), &y[window + 1]).unwrap();
    let second = mhe.solve(None);
    assert!(!second.fallback, "{:?}", second.info.status);
    let prior = mhe.problem().arrival_dense.expect("a dense prior");
    let want = &d["smoothing_prior"];
    let em = worst_rel(&[prior.mean.to_vec()], &[vec_of(&want["mean"])]);
    let want_w = mat::<3>(&want["weight"]);
    let ew = (prior.weight - want_w).amax() / want_w.amax();
    eprintln!("smoothing prior: mean diff {em:.1e}, weight rel diff {ew:.1e}");
    assert!(em < 1e-7, "prior mean {:?} vs {}", prior.mean, want["mean"]);
    assert!(ew < 1e-7, "prior weight {} vs {want_w}", prior.weight);
    // The prior is not the smoothed estimate itself: the correction is what is checked.
    let smoothed = &rows(&d["first"]["states"])[1];
    let moved = (0..3)
        .map(|i| (prior.mean[i] - smoothed[i]).abs())
        .fold(0.0, f64::max);
    assert!(
        moved > 1e-3,
        "the correction moved the mean by only {moved:e}"
    );

    let traj: Vec<Vec<f64>> = mhe.trajectory().iter().map(|x| x.to_vec()).collect();
    let e2 = worst_rel(&traj, &rows(&d["second"]["states"]));
    eprintln!("windows: max state diff {e1:.1e} (first), {e2:.1e} (second)");
    assert!(e2 < 1e-6, "second window: max diff {e2:e}");
    let f = num(&d["second"]["objective"]);
    let rel = (second.info.objective - f).abs() / (1.0 + f.abs());
    assert!(rel < 1e-6, "objective {} vs {f}", second.info.objective);
}
