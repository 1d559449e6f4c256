//! Shared by the step-derivative tests (`models_step_tape.rs`, `solver_derivatives.rs`,
//! `solver_replay.rs`): user models without hand-written derivatives, and the independent
//! reference, second-order dual numbers through the whole discrete step.

// Each test uses a part of this module.
#![allow(dead_code)]

use nalgebra::{Const, SMatrix, U1};
use num_dual::Dual2SVec64;
use proptest::prelude::*;
use recede::model::{lift, Dynamics, Scalar, StepDerivatives, StepModel, Unicycle};

/// The unicycle with only its right-hand side: a user model.
#[derive(Clone, Copy)]
pub struct PlainUnicycle;

impl Dynamics<3, 2> for PlainUnicycle {
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        Unicycle.rhs(x, u)
    }
}

/// Branches on its state and control: `|x|` by comparison, and a saturation.
#[derive(Clone, Copy)]
pub struct Branching;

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

/// A cart-pendulum point `(x, u, w)` across the swing-up's range: the cart within 2 m, the
/// angle a little beyond half a turn either way, rates up to 5 m/s and 10 rad/s, the force
/// within its bound, multipliers up to 10.
pub fn pendulum_point() -> impl Strategy<Value = ([f64; 4], [f64; 1], [f64; 4])> {
    (
        -2.0..2.0f64,
        -4.0..4.0f64,
        -5.0..5.0f64,
        -10.0..10.0f64,
        -80.0..80.0f64,
        proptest::array::uniform4(-10.0..10.0f64),
    )
        .prop_map(|(p, theta, v, omega, force, w)| ([p, theta, v, omega], [force], w))
}

/// `F`, its Jacobian `[A B]` and the Hessian of `w'F` over `(x, u)` by dual numbers through
/// the step (a discretised model or a discrete map).
pub fn dual_reference<M: StepModel<NX, NU>, const NX: usize, const NU: usize, const NZ: usize>(
    d: &M,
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

/// The step derivatives `derive(w)` at `(x, u)` against dual numbers through `reference`:
/// the Jacobians and the `w`-weighted Hessian within [`close`]; with every weight zero (a
/// Gauss-Newton call) the same value and Jacobians and a Hessian that is exactly zero.
/// Returns the weighted derivatives and the reference's value `F`.
pub fn matches_dual_numbers<R, const NX: usize, const NU: usize, const NZ: usize>(
    what: &str,
    derive: impl Fn(&[f64; NX]) -> StepDerivatives<NX, NU>,
    reference: &R,
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> Result<(StepDerivatives<NX, NU>, [f64; NX]), TestCaseError>
where
    R: StepModel<NX, NU>,
{
    let (f, jac_ref, h_ref) = dual_reference::<R, NX, NU, NZ>(reference, x, u, w);
    let s = derive(w);
    let (jac, h) = joint::<NX, NU, NZ>(&s);
    close(&format!("{what} [A B]"), &jac, &jac_ref)?;
    close(&format!("{what} Hessian"), &h, &h_ref)?;
    let g = derive(&[0.0; NX]);
    let (jac_g, h_g) = joint::<NX, NU, NZ>(&g);
    close(&format!("{what} [A B] without weights"), &jac_g, &jac_ref)?;
    prop_assert_eq!(g.f, s.f, "{}: the value depends on the weights", what);
    prop_assert_eq!(jac_g, jac, "{}: the Jacobians depend on the weights", what);
    prop_assert!(h_g.iter().all(|&v| v == 0.0), "{}: {}", what, h_g);
    Ok((s, f))
}

/// `[A B]` and the joint Hessian over `(x, u)` assembled from the blocks.
pub fn joint<const NX: usize, const NU: usize, const NZ: usize>(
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
pub fn close<const R: usize, const C: usize>(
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
