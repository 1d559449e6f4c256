//! The acados swing-up of the pendulum on a cart (a user model, RK4) against CasADi + IPOPT
//! (`reference/cases_pendulum.py`, tol 1e-12, no bound relaxation): objective, controls and
//! states, with the derivatives on the tape and with the code generated from the model (its
//! whole step's and its right-hand side's).

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;

use recede::model::{Discretized, Dynamics};
use recede::ocp::{Ocp, TrackingOcp};
use recede::solver::{SolveStatus, Solver, SolverSettings};
use serde_json::Value;

fn reference() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/reference/pendulum_swing_up.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("json")
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|e| e.as_f64().expect("number"))
                .collect()
        })
        .collect()
}

#[test]
fn cold_swing_up_matches_ipopt() {
    matches_ipopt(cart_pendulum::swing_up());
}

#[test]
fn cold_swing_up_with_generated_derivatives_matches_ipopt() {
    // The whole RK4 step's generated derivatives.
    matches_ipopt(cart_pendulum::swing_up_with(
        cart_pendulum::GeneratedCartPendulum,
    ));
    // The right-hand side's, chained through the stages.
    matches_ipopt(cart_pendulum::swing_up_with(
        cart_pendulum::GeneratedRhsCartPendulum,
    ));
}

fn matches_ipopt<M: Dynamics<4, 1>>(ocp: TrackingOcp<Discretized<M>, 4, 1>) {
    let r = reference();
    assert_eq!(r["horizon"].as_u64(), Some(ocp.horizon() as u64));
    assert_eq!(r["dt"].as_f64(), Some(cart_pendulum::DT));
    let settings = SolverSettings {
        tolerance: 1e-10,
        ..SolverSettings::default()
    };
    let mut solver = Solver::<4, 1>::new(ocp.horizon(), 0, settings).expect("settings");
    solver.initialize_constant(&ocp, cart_pendulum::X0, [0.0]);
    let info = solver.solve(&ocp);
    assert_eq!(info.status, SolveStatus::Converged, "{info:?}");
    let f_ref = r["objective"].as_f64().expect("objective");
    assert!(
        (info.objective - f_ref).abs() <= 1e-10 * f_ref,
        "objective {} vs IPOPT {f_ref}",
        info.objective
    );
    assert!((f_ref - 2242.8281406).abs() < 1e-7);
    let (xs, us) = (rows(&r["states"]), rows(&r["controls"]));
    let it = solver.iterate();
    let mut du = 0.0_f64;
    let mut dx = 0.0_f64;
    for (k, u) in us.iter().enumerate() {
        du = du.max((it.control(k)[0] - u[0]).abs());
    }
    for (k, x) in xs.iter().enumerate() {
        for (a, b) in it.state(k).iter().zip(x) {
            dx = dx.max((a - b).abs());
        }
    }
    assert!(du < 1e-6, "controls differ by {du}");
    assert!(dx < 1e-7, "states differ by {dx}");
    // The force bound is active at the start of the swing-up.
    assert!(us.iter().any(|u| u[0].abs() > 80.0 - 1e-6));
}
