//! Recorded step programs (`recede::model::codegen::StepProgram`), the run-time form of
//! generated code, against second-order dual numbers through the same steps:
//!
//! - the cart pendulum, the unicycle and a model that uses every elementary operation,
//!   Euler and RK4 at random points and sample times: the value is the plain step's bit for
//!   bit, the Jacobians and the weighted Hessian are those of dual numbers, and without
//!   weights the Hessian is exactly zero;
//! - a discrete map recorded with `for_map`;
//! - models written as equations run their programs (`rhs` for both rules, `next` maps),
//!   equations with `abs` (quadratic drag) have one too, while equations that branch
//!   (`min`, `max`) have none and still agree through the tape or dual numbers;
//! - a model that branches is refused;
//! - the flop counts grow with the passes and the rule.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/every_operation.rs"]
mod every_operation;
#[path = "common/step_reference.rs"]
mod step_reference;

use cart_pendulum::CartPendulum;
use every_operation::EveryOperation;
use proptest::prelude::*;
use recede::model::codegen::{CodegenError, StepProgram};
use recede::model::equations::{
    EquationDynamics, EquationMap, EquationModel, EquationStep, Equations,
};
use recede::model::{Discretized, Dynamics, Integrator, StepModel};
use step_reference::{matches_dual_numbers, pendulum_point, Branching, PlainUnicycle};

const RULES: [Integrator; 2] = [Integrator::Euler, Integrator::Rk4];

/// `program`'s derivatives of the step `reference` over `dt` at `(x, u)`: the value is
/// `plain`'s (the recorded model's own step) bit for bit, the rest matches dual numbers
/// through `reference` (with and without weights).
#[allow(clippy::too_many_arguments)]
fn program_agrees<R, const NX: usize, const NU: usize, const NZ: usize>(
    what: &str,
    program: &StepProgram<NX, NU>,
    plain: [f64; NX],
    reference: &R,
    dt: f64,
    x: [f64; NX],
    u: [f64; NU],
    w: [f64; NX],
) -> Result<(), TestCaseError>
where
    R: StepModel<NX, NU>,
{
    let (s, _) = matches_dual_numbers::<_, NX, NU, NZ>(
        what,
        |w| program.derivatives(dt, &x, &u, w),
        reference,
        &x,
        &u,
        &w,
    )?;
    for (i, p) in plain.iter().enumerate() {
        prop_assert_eq!(s.f[i].to_bits(), p.to_bits(), "{}: F{}", what, i);
    }
    Ok(())
}

/// [`program_agrees`] for both rules of a Rust model (`reference`: the same model in
/// operations dual numbers have).
fn model_agrees<M, const NX: usize, const NU: usize, const NZ: usize>(
    model: M,
    reference: impl Dynamics<NX, NU> + Copy,
    dt: f64,
    x: [f64; NX],
    u: [f64; NU],
    w: [f64; NX],
) -> Result<(), TestCaseError>
where
    M: Dynamics<NX, NU> + Copy,
{
    for rule in RULES {
        let program = StepProgram::for_dynamics(&model, rule).expect("no branch");
        let plain = Discretized::new(model, dt, rule).step(&x, &u);
        let step = Discretized::new(reference, dt, rule);
        let what = format!("{rule:?}");
        program_agrees::<_, NX, NU, NZ>(&what, &program, plain, &step, dt, x, u, w)?;
    }
    Ok(())
}

fn pendulum_rhs() -> Vec<String> {
    cart_pendulum::RHS_EQUATIONS.map(String::from).to_vec()
}

/// The pendulum's explicit Euler map over 0.05 s written as `next` equations.
fn pendulum_map() -> Vec<String> {
    let rhs = pendulum_rhs();
    ["x", "theta", "v", "omega"]
        .iter()
        .zip(&rhs)
        .map(|(s, f)| format!("{s} + 0.05*({f})"))
        .collect()
}

/// A saturated pendulum: `min`/`max` clip the force, so the equations branch.
fn clipped_rhs() -> Vec<String> {
    pendulum_rhs()
        .iter()
        .map(|f| f.replace('F', "max(-20, min(F, 20))"))
        .collect()
}

/// A pendulum with quadratic drag on the cart, `abs(v)*v`: `abs` does not branch.
fn drag_rhs() -> Vec<String> {
    let mut rhs = pendulum_rhs();
    rhs[2] = format!("{} - 0.3*abs(v)*v", rhs[2]);
    rhs
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn cart_pendulum_program_matches_dual_numbers(
        (x, u, w) in pendulum_point(),
        dt in prop_oneof![Just(cart_pendulum::DT), 0.001..0.2f64],
    ) {
        model_agrees::<_, 4, 1, 5>(CartPendulum, CartPendulum, dt, x, u, w)?;
    }

    #[test]
    fn unicycle_program_matches_dual_numbers(
        x in proptest::array::uniform3(-5.0..5.0f64),
        speed in -2.0..2.0f64,
        turn in -3.0..3.0f64,
        w in proptest::array::uniform3(-10.0..10.0f64),
    ) {
        model_agrees::<_, 3, 2, 5>(PlainUnicycle, PlainUnicycle, 0.1, x, [speed, turn], w)?;
    }

    #[test]
    fn every_operation_program_matches_dual_numbers(
        x in proptest::array::uniform3(-1.0..1.0f64),
        u in proptest::array::uniform2(-1.0..1.0f64),
        w in proptest::array::uniform3(-10.0..10.0f64),
    ) {
        model_agrees::<_, 3, 2, 5>(EveryOperation::<false>, EveryOperation::<true>, 0.05, x, u, w)?;
    }

    /// A discrete map's program ignores `dt`: the map's own sample time is written in.
    #[test]
    fn a_map_program_matches_dual_numbers((x, u, w) in pendulum_point(), dt in 0.0..1.0f64) {
        let map = Discretized::new(CartPendulum, 0.03, Integrator::Rk4);
        let program = StepProgram::for_map(&map).expect("no branch");
        let plain = map.step(&x, &u);
        program_agrees::<_, 4, 1, 5>("map", &program, plain, &map, dt, x, u, w)?;
    }

    /// The equation pendulum runs its programs: the solver's step derivatives are the
    /// program's exactly, and they match dual numbers through the equations for both rules.
    #[test]
    fn equation_models_run_their_programs((x, u, w) in pendulum_point()) {
        let eq = EquationDynamics::<4, 1>::new(&cart_pendulum::equation_spec(Equations::Rhs(pendulum_rhs())))
            .expect("valid");
        for rule in RULES {
            let program = eq.step_program(rule).expect("the pendulum has no branch");
            let step = Discretized::new(eq.clone(), 0.05, rule);
            let used = step.step_derivatives(&x, &u, &w).expect("derivatives");
            prop_assert_eq!(used, program.derivatives(0.05, &x, &u, &w));
            let (what, plain) = (format!("{rule:?}"), step.step(&x, &u));
            program_agrees::<_, 4, 1, 5>(&what, program, plain, &step, 0.05, x, u, w)?;
        }
        let model = EquationModel::new(&cart_pendulum::equation_spec(Equations::Next(pendulum_map())))
            .expect("valid");
        let map = EquationMap::<4, 1>::from_model(model.clone()).expect("discrete");
        let program = map.step_program().expect("the map has no branch");
        let plain = map.step(&x, &u);
        program_agrees::<_, 4, 1, 5>("next", program, plain, &map, 0.05, x, u, w)?;
        let step = EquationStep::<4, 1>::from_model(model, 0.05, Integrator::Euler).expect("ok");
        let used = step.step_derivatives(&x, &u, &w).expect("derivatives");
        prop_assert_eq!(used, program.derivatives(0.0, &x, &u, &w));
    }

    /// Equations with `abs` have programs, and on either side of the kink they match dual
    /// numbers through the equations (whose `abs` is the dual number's own).
    #[test]
    fn abs_equations_run_programs((x, u, w) in pendulum_point()) {
        let eq = EquationDynamics::<4, 1>::new(&cart_pendulum::equation_spec(Equations::Rhs(drag_rhs())))
            .expect("valid");
        for rule in RULES {
            let program = eq.step_program(rule).expect("abs does not branch");
            let step = Discretized::new(eq.clone(), 0.05, rule);
            let used = step.step_derivatives(&x, &u, &w).expect("derivatives");
            prop_assert_eq!(used, program.derivatives(0.05, &x, &u, &w));
            let (what, plain) = (format!("drag {rule:?}"), step.step(&x, &u));
            program_agrees::<_, 4, 1, 5>(&what, program, plain, &step, 0.05, x, u, w)?;
        }
    }

    /// Equations that clip with `min` and `max` have no program, and their derivatives
    /// still match dual numbers on the branch the point takes (the tape records each point).
    #[test]
    fn branching_equations_fall_back((x, u, w) in pendulum_point()) {
        let eq = EquationDynamics::<4, 1>::new(&cart_pendulum::equation_spec(Equations::Rhs(clipped_rhs())))
            .expect("valid");
        for rule in RULES {
            prop_assert!(eq.step_program(rule).is_none());
            let step = Discretized::new(eq.clone(), 0.05, rule);
            matches_dual_numbers::<_, 4, 1, 5>(
                &format!("clipped {rule:?}"),
                |w| step.step_derivatives(&x, &u, w).expect("tape"),
                &step,
                &x,
                &u,
                &w,
            )?;
        }
    }
}

#[test]
fn the_programs_are_as_small_as_the_generated_code() {
    // The equation pendulum's RK4 program evaluates about what the generated step file of
    // the same model does (142 operations): the equations' tape shares the same
    // subexpressions as the Rust model.
    let eq = EquationDynamics::<4, 1>::new(&cart_pendulum::equation_spec(Equations::Rhs(
        pendulum_rhs(),
    )))
    .expect("valid");
    let rust = StepProgram::for_dynamics(&CartPendulum, Integrator::Rk4).expect("no branch");
    let equations = eq.step_program(Integrator::Rk4).expect("no branch");
    assert!(rust.operations() <= 150, "{}", rust.operations());
    assert!(
        equations.operations() <= rust.operations() + 20,
        "{} against {}",
        equations.operations(),
        rust.operations()
    );
}

#[test]
fn a_model_that_branches_is_refused() {
    for rule in RULES {
        assert_eq!(
            StepProgram::for_dynamics(&Branching, rule).unwrap_err(),
            CodegenError::Branches
        );
    }
    let map = Discretized::new(Branching, 0.1, Integrator::Euler);
    assert_eq!(
        StepProgram::for_map(&map).unwrap_err(),
        CodegenError::Branches
    );
}

#[test]
fn flop_counts_follow_the_passes() {
    let rk4 = StepProgram::for_dynamics(&CartPendulum, Integrator::Rk4).expect("no branch");
    let euler = StepProgram::for_dynamics(&CartPendulum, Integrator::Euler).expect("no branch");
    for p in [&rk4, &euler] {
        // Every operation writes at least its value; the Hessian passes only add.
        assert!(p.flops(false) >= p.operations());
        assert!(p.flops(true) > p.flops(false));
    }
    // Four right-hand sides and their chaining against one.
    assert!(rk4.flops(false) > 3 * euler.flops(false));
    assert!(rk4.flops(true) > 3 * euler.flops(true));
}
