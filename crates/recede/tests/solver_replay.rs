//! The whole step recorded on the operation tape at each point gives the same derivatives
//! as the right-hand side recorded at each stage point and propagated through the stages
//! (the earlier path), on the built-in models stripped of their hand-written derivatives
//! and on the cart pendulum; and stays right when the model changes branch or when another
//! instance of the same type (other constants) is differentiated at the same time.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/step_reference.rs"]
mod step_reference;

use recede::model::{
    Bicycle, Discretized, Dynamics, Integrator, Scalar, StepDerivatives, Unicycle, UnicycleDynamic,
};
use step_reference::Branching;

/// A model with only its right-hand side (its hand-written derivatives hidden).
#[derive(Clone, Copy)]
struct Plain<M>(M);

impl<M: Dynamics<NX, NU>, const NX: usize, const NU: usize> Dynamics<NX, NU> for Plain<M> {
    fn rhs<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX] {
        self.0.rhs(x, u)
    }
}

fn max_diff<const NX: usize, const NU: usize>(
    a: &StepDerivatives<NX, NU>,
    b: &StepDerivatives<NX, NU>,
) -> f64 {
    [
        (a.f - b.f).amax(),
        (a.a - b.a).amax(),
        (a.b - b.b).amax(),
        (a.hxx - b.hxx).amax(),
        (a.hux - b.hux).amax(),
        (a.huu - b.huu).amax(),
    ]
    .into_iter()
    .fold(0.0, f64::max)
}

fn scale<const NX: usize, const NU: usize>(a: &StepDerivatives<NX, NU>) -> f64 {
    1.0 + [
        a.f.amax(),
        a.a.amax(),
        a.b.amax(),
        a.hxx.amax(),
        a.hux.amax(),
        a.huu.amax(),
    ]
    .into_iter()
    .fold(0.0, f64::max)
}

/// The tape against recording at every stage point, for both rules, at a few points
/// `(x, u, w)` made from `base` by deterministic offsets; a second evaluation at the same
/// point agrees too.
fn agree<M: Dynamics<NX, NU> + Copy, const NX: usize, const NU: usize>(
    model: M,
    dt: f64,
    base: ([f64; NX], [f64; NU]),
) {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let d = Discretized::new(model, dt, integrator);
        for p in 0..5 {
            let s = p as f64;
            let x: [f64; NX] =
                std::array::from_fn(|i| base.0[i] + 0.3 * s * ((i + 1) as f64).sin());
            let u: [f64; NU] =
                std::array::from_fn(|i| base.1[i] - 0.2 * s * ((i + 2) as f64).cos());
            let w: [f64; NX] = std::array::from_fn(|i| 1.5 - 0.7 * i as f64 + 0.1 * s);
            let replayed = d.step_derivatives(&x, &u, &w).expect("replayed");
            let recorded = d.step_derivatives_recorded(&x, &u, &w).expect("recorded");
            let err = max_diff(&replayed, &recorded);
            assert!(
                err <= 1e-12 * scale(&recorded),
                "{integrator:?} point {p}: {err:e}"
            );
            let again = d.step_derivatives(&x, &u, &w).expect("replayed again");
            assert_eq!(max_diff(&again, &replayed), 0.0);
        }
    }
}

#[test]
fn replay_matches_recording_on_the_unicycle() {
    agree(Plain(Unicycle), 0.1, ([0.3, -0.2, 0.4], [0.5, 0.2]));
}

#[test]
fn replay_matches_recording_on_the_bicycle() {
    agree(
        Plain(Bicycle::default()),
        0.1,
        ([0.3, -0.2, 0.4, 0.8], [0.5, 0.2]),
    );
}

#[test]
fn replay_matches_recording_on_the_dynamic_unicycle() {
    agree(
        Plain(UnicycleDynamic),
        0.1,
        ([0.3, -0.2, 0.4, 0.7, 0.1], [0.5, 0.2]),
    );
}

#[test]
fn replay_matches_recording_on_the_cart_pendulum() {
    agree(
        cart_pendulum::CartPendulum,
        cart_pendulum::DT,
        ([0.1, 2.9, 0.3, -0.4], [12.0]),
    );
}

#[test]
fn replay_matches_hand_written_derivatives() {
    let (x, u, w) = ([0.3, -0.2, 0.4], [0.5, 0.2], [1.5, -2.0, 0.7]);
    {
        let integrator = Integrator::Rk4;
        let own = Discretized::new(Unicycle, 0.1, integrator)
            .step_derivatives(&x, &u, &w)
            .expect("hand-written");
        let replayed = Discretized::new(Plain(Unicycle), 0.1, integrator)
            .step_derivatives(&x, &u, &w)
            .expect("replayed");
        assert!(max_diff(&own, &replayed) < 1e-13, "{integrator:?}");
    }
}

#[test]
fn a_model_that_changes_branch_is_recorded_again() {
    let d = Discretized::new(Branching, 0.1, Integrator::Rk4);
    let w = [0.7, -1.3];
    // Alternate between the branches, so the cached program is always for the other one.
    for (x, u) in [
        ([0.5, 0.2], [0.3]),
        ([-0.5, 0.2], [1.5]),
        ([0.6, -0.1], [0.2]),
        ([-0.4, 0.3], [2.0]),
        ([0.5, 0.2], [0.3]),
    ] {
        let replayed = d.step_derivatives(&x, &u, &w).expect("replayed");
        let recorded = d.step_derivatives_recorded(&x, &u, &w).expect("recorded");
        assert!(max_diff(&replayed, &recorded) <= 1e-12 * scale(&recorded));
    }
}

/// A pendulum whose length is a field: instances of one type with other constants.
#[derive(Clone, Copy)]
struct Pendulum {
    length: f64,
}

impl Dynamics<2, 1> for Pendulum {
    fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        [x[1], x[0].sin() * (-9.81 / self.length) + u[0]]
    }
}

#[test]
fn instances_with_other_constants_keep_their_own_derivatives() {
    let (x, u, w) = ([0.4, -0.3], [0.2], [1.0, 2.0]);
    let mut d = Discretized::new(Pendulum { length: 1.0 }, 0.05, Integrator::Rk4);
    let other = Discretized::new(Pendulum { length: 0.3 }, 0.05, Integrator::Rk4);
    for _ in 0..2 {
        for m in [&d, &other] {
            let replayed = m.step_derivatives(&x, &u, &w).expect("replayed");
            let recorded = m.step_derivatives_recorded(&x, &u, &w).expect("recorded");
            assert!(max_diff(&replayed, &recorded) <= 1e-12 * scale(&recorded));
        }
    }
    // The same instance (same address) with a new constant.
    d.model.length = 2.0;
    let replayed = d.step_derivatives(&x, &u, &w).expect("replayed");
    let recorded = d.step_derivatives_recorded(&x, &u, &w).expect("recorded");
    assert!(max_diff(&replayed, &recorded) <= 1e-12 * scale(&recorded));
    assert!((replayed.a[(1, 0)] - recorded.a[(1, 0)]).abs() < 1e-15);
}
