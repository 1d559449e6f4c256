//! The step derivatives of models without hand-written derivatives (the whole discrete step
//! recorded on the operation tape and swept) against second-order dual numbers through the
//! whole step, at random points, for both rules: the cart pendulum, the unicycle stripped
//! of its own derivatives, and a model that branches on its inputs (so that a point on one
//! branch follows a point on the other).

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;

use nalgebra::{Const, SMatrix, U1};
use num_dual::Dual2SVec64;
use proptest::prelude::*;
use recede::model::{lift, Discretized, Dynamics, Integrator, Scalar, StepDerivatives, Unicycle};

/// The unicycle with only its right-hand side: a user model.
#[derive(Clone, Copy)]
struct PlainUnicycle;

impl Dynamics<3, 2> for PlainUnicycle {
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        Unicycle.rhs(x, u)
    }
}

/// Branches on its state and control: `|x|` by comparison, and a saturation.
#[derive(Clone, Copy)]
struct Branching;

impl Dynamics<2, 1> for Branching {
    fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        let a = if x[0] > 0.0 {
            x[0] * x[1]
        } else {
            -x[0] * x[0]
        };
        let b = if u[0] > 1.0 {
            lift::<S>(1.0)
        } else {
            u[0] * u[0]
        };
        [a + b, x[1].sin() * x[0]]
    }
}

/// `F`, `[A B]` and the Hessian of `w'F` over `(x, u)` by dual numbers through the step.
fn duals<M: Dynamics<NX, NU>, const NX: usize, const NU: usize, const NZ: usize>(
    d: &Discretized<M>,
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> ([f64; NX], SMatrix<f64, NX, NZ>, SMatrix<f64, NZ, NZ>) {
    type D<const N: usize> = Dual2SVec64<N>;
    let xd: [D<NZ>; NX] = std::array::from_fn(|i| D::<NZ>::from_re(x[i]).derivative(i));
    let ud: [D<NZ>; NU] = std::array::from_fn(|i| D::<NZ>::from_re(u[i]).derivative(NX + i));
    let f = d.step(&xd, &ud);
    let mut jac = SMatrix::<f64, NX, NZ>::zeros();
    let mut lag = D::<NZ>::from_re(0.0);
    for i in 0..NX {
        let g: SMatrix<f64, 1, NZ> = f[i].v1.unwrap_generic(U1, Const::<NZ>);
        jac.set_row(i, &g);
        lag += f[i] * w[i];
    }
    (
        f.map(|v| v.re),
        jac,
        lag.v2.unwrap_generic(Const::<NZ>, Const::<NZ>),
    )
}

/// `[A B]` and the joint Hessian assembled from the blocks.
fn joint<const NX: usize, const NU: usize, const NZ: usize>(
    s: &StepDerivatives<NX, NU>,
) -> (SMatrix<f64, NX, NZ>, SMatrix<f64, NZ, NZ>) {
    let mut jac = SMatrix::<f64, NX, NZ>::zeros();
    let mut h = SMatrix::<f64, NZ, NZ>::zeros();
    for i in 0..NX {
        for j in 0..NX {
            jac[(i, j)] = s.a[(i, j)];
            h[(i, j)] = s.hxx[(i, j)];
        }
        for j in 0..NU {
            jac[(i, NX + j)] = s.b[(i, j)];
            h[(NX + j, i)] = s.hux[(j, i)];
            h[(i, NX + j)] = s.hux[(j, i)];
        }
    }
    for i in 0..NU {
        for j in 0..NU {
            h[(NX + i, NX + j)] = s.huu[(i, j)];
        }
    }
    (jac, h)
}

/// Every entry within `1e-12` of the reference, relative to the reference's largest entry.
fn close<const R: usize, const C: usize>(
    what: &str,
    a: &SMatrix<f64, R, C>,
    reference: &SMatrix<f64, R, C>,
) -> Result<(), TestCaseError> {
    let err = (a - reference).amax();
    let tol = 1e-12 * reference.amax().max(f64::MIN_POSITIVE);
    prop_assert!(
        err <= tol,
        "{what}: error {err:e} above {tol:e}\n{a}\nvs {reference}"
    );
    Ok(())
}

/// The tape's derivatives against dual numbers at `(x, u, w)`, for both rules.
fn agree<M: Dynamics<NX, NU> + Copy, const NX: usize, const NU: usize, const NZ: usize>(
    model: M,
    dt: f64,
    x: [f64; NX],
    u: [f64; NU],
    w: [f64; NX],
) -> Result<(), TestCaseError> {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let d = Discretized::new(model, dt, integrator);
        let s = d.step_derivatives(&x, &u, &w).expect("step derivatives");
        let (f, jac_ref, h_ref) = duals::<M, NX, NU, NZ>(&d, &x, &u, &w);
        let (jac, h) = joint::<NX, NU, NZ>(&s);
        // The values are the plain evaluation's, bit for bit.
        let plain = d.step(&x, &u);
        for i in 0..NX {
            prop_assert_eq!(
                s.f[i].to_bits(),
                plain[i].to_bits(),
                "{:?} F{}",
                integrator,
                i
            );
            prop_assert!((s.f[i] - f[i]).abs() <= 1e-14 * f[i].abs().max(1.0));
        }
        close(&format!("{integrator:?} [A B]"), &jac, &jac_ref)?;
        close(&format!("{integrator:?} Hessian"), &h, &h_ref)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn cart_pendulum_matches_dual_numbers(
        p in -2.0..2.0f64,
        theta in -4.0..4.0f64,
        v in -5.0..5.0f64,
        omega in -10.0..10.0f64,
        force in -80.0..80.0f64,
        w in proptest::array::uniform4(-10.0..10.0f64),
    ) {
        agree::<_, 4, 1, 5>(
            cart_pendulum::CartPendulum,
            cart_pendulum::DT,
            [p, theta, v, omega],
            [force],
            w,
        )?;
    }

    #[test]
    fn unicycle_matches_dual_numbers(
        x in proptest::array::uniform3(-5.0..5.0f64),
        speed in -2.0..2.0f64,
        turn in -3.0..3.0f64,
        w in proptest::array::uniform3(-10.0..10.0f64),
    ) {
        agree::<_, 3, 2, 5>(PlainUnicycle, 0.1, x, [speed, turn], w)?;
    }

    #[test]
    fn a_branching_model_matches_dual_numbers_on_either_branch(
        x in proptest::array::uniform2(-2.0..2.0f64),
        u in -3.0..3.0f64,
        w in proptest::array::uniform2(-5.0..5.0f64),
    ) {
        // The opposite point first, so that the tape last held the other branch.
        agree::<_, 2, 1, 3>(Branching, 0.1, [-x[0], x[1]], [2.0 - u], w)?;
        agree::<_, 2, 1, 3>(Branching, 0.1, x, [u], w)?;
    }
}
