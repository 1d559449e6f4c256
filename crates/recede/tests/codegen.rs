//! Generated derivative code (`recede::model::codegen`):
//!
//! - the committed generated files are what the generator writes today (after a change to
//!   the generator or to a model, rewrite them with `RECEDE_BLESS=1 cargo test --test
//!   codegen`);
//! - the generated derivatives of the cart pendulum and of a model that uses every
//!   elementary operation agree with second-order dual numbers through the Euler and RK4
//!   steps at random points, and their values are the plain evaluation's bit for bit;
//! - so does the cart pendulum's generated whole RK4 step at any sample time, which
//!   `Discretized` uses for RK4, falling back to the right-hand side's for Euler;
//! - models that branch on their values and names that are not identifiers are refused.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/every_operation.rs"]
mod every_operation;
#[path = "common/generated_unicycle.rs"]
mod generated_unicycle;
#[path = "common/step_reference.rs"]
mod step_reference;

mod generated {
    include!("common/every_operation_derivatives.rs");
}

use every_operation::EveryOperation;
use generated_unicycle::GeneratedUnicycle;
use proptest::prelude::*;
use recede::model::codegen::{rhs_derivatives_source, step_derivatives_source, CodegenError};
use recede::model::{Discretized, Dynamics, Integrator, RhsDerivatives, Scalar};
use step_reference::{matches_dual_numbers, pendulum_point, Branching, PlainUnicycle};

/// [`EveryOperation`] with its generated derivatives.
#[derive(Clone, Copy)]
struct GeneratedEveryOperation;

impl Dynamics<3, 2> for GeneratedEveryOperation {
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        EveryOperation::<false>.rhs(x, u)
    }

    fn rhs_derivatives(
        &self,
        x: &[f64; 3],
        u: &[f64; 2],
        w: &[f64; 3],
    ) -> Option<RhsDerivatives<3, 2>> {
        Some(generated::every_operation_derivatives(x, u, w))
    }
}

/// The committed file at `path` (from the crate root) is `source`; with `RECEDE_BLESS=1`
/// it is rewritten instead.
fn up_to_date(path: &str, source: &str) {
    let full = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
    if std::env::var_os("RECEDE_BLESS").is_some_and(|v| v == "1") {
        std::fs::write(&full, source).expect("write the generated file");
        return;
    }
    let committed = std::fs::read_to_string(&full).expect("the generated file");
    assert!(
        committed == source,
        "{path} is not what the generator writes today: rewrite it with \
         `RECEDE_BLESS=1 cargo test -p recede --test codegen`"
    );
}

#[test]
fn committed_files_are_what_the_generator_writes() {
    let pendulum =
        rhs_derivatives_source(&cart_pendulum::CartPendulum, "cart_pendulum_derivatives")
            .expect("the pendulum has no branch");
    up_to_date("examples/support/cart_pendulum_derivatives.rs", &pendulum);
    let pendulum_step = step_derivatives_source(
        &cart_pendulum::CartPendulum,
        Integrator::Rk4,
        "cart_pendulum_step",
    )
    .expect("the pendulum has no branch");
    up_to_date("examples/support/cart_pendulum_step.rs", &pendulum_step);
    let every = rhs_derivatives_source(&EveryOperation::<false>, "every_operation_derivatives")
        .expect("no branch");
    up_to_date("tests/common/every_operation_derivatives.rs", &every);
    let unicycle =
        rhs_derivatives_source(&PlainUnicycle, "plain_unicycle_derivatives").expect("no branch");
    up_to_date("tests/common/unicycle_derivatives.rs", &unicycle);
    // Every kind of operation is in the test model's code.
    for call in [
        "Unary::Abs",
        "Unary::Recip",
        "Unary::Powi(3)",
        "Unary::Powi(-2)",
        "Unary::Powf(1.7)",
        "Unary::Sqrt",
        "Unary::Cbrt",
        "Unary::Exp,",
        "Unary::Exp2",
        "Unary::ExpM1",
        "Unary::Ln,",
        "Unary::Log(3.0)",
        "Unary::Log2",
        "Unary::Log10",
        "Unary::Ln1p",
        "Unary::Sin",
        "Unary::Cos",
        "Unary::Tan,",
        "Unary::Asin",
        "Unary::Acos",
        "Unary::Atan,",
        "Unary::Sinh",
        "Unary::Cosh",
        "Unary::Tanh",
        "Unary::Asinh",
        "Unary::Acosh",
        "Unary::Atanh",
        "Binary::Div",
        "Binary::Rem",
        "Binary::Atan2",
        " = -x[0];",
        " * ",
        " / 4.0;",
        " + ",
        " - ",
    ] {
        assert!(every.contains(call), "no {call} in\n{every}");
    }
}

/// The generated model's right-hand side value is the plain one bit for bit, and its step
/// derivatives (both rules, with and without weights) are those of dual numbers through the
/// reference model's step.
fn agree<G, R, const NX: usize, const NU: usize, const NZ: usize>(
    generated: G,
    reference: R,
    dt: f64,
    x: [f64; NX],
    u: [f64; NU],
    w: [f64; NX],
) -> Result<(), TestCaseError>
where
    G: Dynamics<NX, NU> + Copy,
    R: Dynamics<NX, NU> + Copy,
{
    let d = generated.rhs_derivatives(&x, &u, &w).expect("generated");
    let plain = generated.rhs(&x, &u);
    for (i, p) in plain.iter().enumerate() {
        prop_assert_eq!(d.f[i].to_bits(), p.to_bits(), "f{}", i);
    }
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let step = Discretized::new(generated, dt, integrator);
        matches_dual_numbers::<_, NX, NU, NZ>(
            &format!("{integrator:?}"),
            |w| step.step_derivatives(&x, &u, w).expect("step derivatives"),
            &Discretized::new(reference, dt, integrator),
            &x,
            &u,
            &w,
        )?;
    }
    Ok(())
}

/// The cart pendulum's generated whole RK4 step at `(x, u)` over `dt`: its value is the
/// plain step's bit for bit, its derivatives are those of dual numbers (with and without
/// weights), and `Discretized` returns exactly it. For the Euler rule the function
/// declines, and `Discretized` still agrees with dual numbers through the right-hand
/// side's generated code.
fn step_agrees(dt: f64, x: [f64; 4], u: [f64; 1], w: [f64; 4]) -> Result<(), TestCaseError> {
    use cart_pendulum::{cart_pendulum_step, CartPendulum, GeneratedCartPendulum};
    let reference = Discretized::new(CartPendulum, dt, Integrator::Rk4);
    let s = cart_pendulum_step(dt, Integrator::Rk4, &x, &u, &w).expect("generated for RK4");
    for (i, p) in reference.step(&x, &u).iter().enumerate() {
        prop_assert_eq!(s.f[i].to_bits(), p.to_bits(), "F{}", i);
    }
    matches_dual_numbers::<_, 4, 1, 5>(
        "whole step",
        |w| cart_pendulum_step(dt, Integrator::Rk4, &x, &u, w).expect("generated"),
        &reference,
        &x,
        &u,
        &w,
    )?;
    let used = Discretized::new(GeneratedCartPendulum, dt, Integrator::Rk4)
        .step_derivatives(&x, &u, &w)
        .expect("step derivatives");
    prop_assert_eq!(used, s, "Discretized did not use the generated step");
    prop_assert!(
        cart_pendulum_step(dt, Integrator::Euler, &x, &u, &w).is_none(),
        "the RK4 code answered for Euler"
    );
    let euler = Discretized::new(GeneratedCartPendulum, dt, Integrator::Euler);
    matches_dual_numbers::<_, 4, 1, 5>(
        "Euler",
        |w| euler.step_derivatives(&x, &u, w).expect("step derivatives"),
        &Discretized::new(CartPendulum, dt, Integrator::Euler),
        &x,
        &u,
        &w,
    )?;
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn generated_cart_pendulum_matches_dual_numbers((x, u, w) in pendulum_point()) {
        agree::<_, _, 4, 1, 5>(
            cart_pendulum::GeneratedRhsCartPendulum,
            cart_pendulum::CartPendulum,
            cart_pendulum::DT,
            x,
            u,
            w,
        )?;
    }

    #[test]
    fn generated_pendulum_step_matches_dual_numbers(
        (x, u, w) in pendulum_point(),
        dt in prop_oneof![Just(cart_pendulum::DT), 0.001..0.2f64],
    ) {
        step_agrees(dt, x, u, w)?;
    }

    #[test]
    fn generated_unicycle_matches_dual_numbers(
        x in proptest::array::uniform3(-5.0..5.0f64),
        speed in -2.0..2.0f64,
        turn in -3.0..3.0f64,
        w in proptest::array::uniform3(-10.0..10.0f64),
    ) {
        agree::<_, _, 3, 2, 5>(GeneratedUnicycle, PlainUnicycle, 0.1, x, [speed, turn], w)?;
    }

    #[test]
    fn every_generated_operation_matches_dual_numbers(
        x in proptest::array::uniform3(-1.0..1.0f64),
        u in proptest::array::uniform2(-1.0..1.0f64),
        w in proptest::array::uniform3(-10.0..10.0f64),
    ) {
        agree::<_, _, 3, 2, 5>(GeneratedEveryOperation, EveryOperation::<true>, 0.05, x, u, w)?;
    }
}

#[test]
fn a_model_that_branches_is_refused() {
    assert_eq!(
        rhs_derivatives_source(&Branching, "branching").unwrap_err(),
        CodegenError::Branches
    );
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        assert_eq!(
            step_derivatives_source(&Branching, integrator, "branching").unwrap_err(),
            CodegenError::Branches
        );
    }
}

#[test]
fn a_function_name_must_be_an_identifier() {
    for bad in ["", "2fast", "has space", "a-b", "_"] {
        assert_eq!(
            rhs_derivatives_source(&cart_pendulum::CartPendulum, bad).unwrap_err(),
            CodegenError::Name(bad.to_string()),
            "{bad:?}"
        );
    }
    assert!(rhs_derivatives_source(&cart_pendulum::CartPendulum, "_ok2").is_ok());
    let pendulum = cart_pendulum::CartPendulum;
    assert_eq!(
        step_derivatives_source(&pendulum, Integrator::Euler, "a-b").unwrap_err(),
        CodegenError::Name("a-b".to_string())
    );
}
