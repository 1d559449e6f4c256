//! The step derivatives of models without hand-written derivatives (the whole discrete step
//! recorded on the operation tape and swept) against second-order dual numbers through the
//! whole step, at random points, for both rules: the cart pendulum, the unicycle stripped
//! of its own derivatives, a model that branches on its inputs (so that a point on one
//! branch follows a point on the other), one whose outputs are a constant or affine in one
//! input (no node of their own) with inputs that nothing reads, and a linear one (no
//! operation at all on its inputs). Each case also without weights (a Gauss-Newton
//! iteration): the same Jacobians and a zero Hessian.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/step_reference.rs"]
mod step_reference;

use proptest::prelude::*;
use recede::model::{lift, Discretized, Dynamics, Integrator, Scalar};
use step_reference::{matches_dual_numbers, pendulum_point, Branching, PlainUnicycle};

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
        // Without weights (Gauss-Newton) the tape skips the reverse sweep: the same value
        // and Jacobians, and a Hessian that is exactly zero (checked by the helper).
        let (s, f) = matches_dual_numbers::<_, NX, NU, NZ>(
            &format!("{integrator:?}"),
            |w| d.step_derivatives(&x, &u, w).expect("step derivatives"),
            &d,
            &x,
            &u,
            &w,
        )?;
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
    }
    Ok(())
}

/// Outputs that record no operation (a constant, an input, an affine map of an input) next
/// to a product, with two inputs (`x1`, `u0`) that no operation reads.
#[derive(Clone, Copy)]
struct Sparse;

impl Dynamics<3, 2> for Sparse {
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        [lift::<S>(2.0), x[0] * (-3.0) + 1.0, x[2] * u[1] * x[0]]
    }
}

/// Linear: no operation reads an input (every output is affine in one).
#[derive(Clone, Copy)]
struct Linear;

impl Dynamics<2, 1> for Linear {
    fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        [x[1], u[0] * 0.5 - 1.0]
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn cart_pendulum_matches_dual_numbers((x, u, w) in pendulum_point()) {
        agree::<_, 4, 1, 5>(
            cart_pendulum::CartPendulum,
            cart_pendulum::DT,
            x,
            u,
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

    #[test]
    fn outputs_without_operations_and_unread_inputs_match_dual_numbers(
        x in proptest::array::uniform3(-3.0..3.0f64),
        u in proptest::array::uniform2(-3.0..3.0f64),
        w in proptest::array::uniform3(-5.0..5.0f64),
    ) {
        agree::<_, 3, 2, 5>(Sparse, 0.1, x, u, w)?;
        agree::<_, 2, 1, 3>(Linear, 0.1, [x[0], x[1]], [u[0]], [w[0], w[1]])?;
    }
}
