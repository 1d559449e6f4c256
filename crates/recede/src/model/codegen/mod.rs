//! Generated derivative code: a model's right-hand side written out once as a straight-line
//! Rust function of its exact derivatives, the way CasADi and acados generate C.
//!
//! A model without hand-written derivatives is differentiated on an operation tape recorded
//! afresh at every point ([`super::Discretized::step_derivatives`]): general, but every
//! evaluation pays for the recording and for sweeping every tangent lane, zero or not.
//! [`rhs_derivatives_source`] records the right-hand side once, symbolically, and writes a
//! function that computes `f`, its Jacobians and the `w`-weighted Hessian of its components
//! (a [`super::RhsDerivatives`]) with only the nonzero paths left in; the model's
//! [`super::Dynamics::rhs_derivatives`] returns it, and the compiler optimises it like any
//! hand-written code. Euler and RK4 steps chain it through their stages.
//!
//! [`step_derivatives_source`] goes one level up: it records the whole discrete step of a
//! rule (the rule's stages around the right-hand side) and writes its
//! [`super::StepDerivatives`] for [`super::Dynamics::step_derivatives`]. The compiler then
//! sees the stages as one program, which halves the cost of an RK4 step again. The sample
//! time stays an input of the generated function; the rule is written in, and the function
//! answers `None` for the other.
//!
//! ```
//! use recede::model::{codegen, lift, Dynamics, Scalar};
//!
//! /// A pendulum: angle and rate, driven by a torque.
//! struct Pendulum;
//!
//! impl Dynamics<2, 1> for Pendulum {
//!     fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
//!         [x[1], x[0].sin() * (-9.81) + u[0] - x[1] * lift::<S>(0.1)]
//!     }
//! }
//!
//! // Written to a file once (for example by a test that also checks it is up to date),
//! // then `include!`d next to the model, whose `rhs_derivatives` returns
//! // `Some(pendulum_derivatives(x, u, w))`.
//! let source = codegen::rhs_derivatives_source(&Pendulum, "pendulum_derivatives").unwrap();
//! assert!(source.contains("pub fn pendulum_derivatives("));
//!
//! // The whole RK4 step, for `Dynamics::step_derivatives`, which returns
//! // `pendulum_step(dt, integrator, x, u, w)`.
//! let rk4 = recede::model::Integrator::Rk4;
//! let source = codegen::step_derivatives_source(&Pendulum, rk4, "pendulum_step").unwrap();
//! assert!(source.contains("pub fn pendulum_step(dt: f64,"));
//! ```
//!
//! For a model that is not compiled ahead of time (equations from a scenario file or from
//! Python), [`StepProgram`] keeps the same recording as data: the whole step's sparse
//! derivative program as index lists, run at every point without a compiler (a model written
//! as equations records its own).
//!
//! The recording is symbolic, so it cannot follow a branch: a right-hand side that compares
//! a value or takes its sign ([`CodegenError::Branches`]) stays on the tape. Anything read
//! from the model as a plain `f64` (its parameters) is written into the code as a constant:
//! regenerate when it changes.

mod emit;
mod program;
mod record;

use super::discrete::integrate;
use super::{Dynamics, Integrator};
use record::Sym;
use std::fmt::Write;

pub use super::discrete::ops::{Binary, Unary};
pub use program::{OutputProgram, StepProgram};

/// Why no code was generated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodegenError {
    /// The function name is not a Rust identifier.
    #[error("function name {0:?} is not a Rust identifier (letters, digits and `_`, not starting with a digit)")]
    Name(String),
    /// The right-hand side compared a value or took its sign, so its operations may depend
    /// on the point: straight-line code would be right only on one branch.
    #[error(
        "the right-hand side compares a value or takes its sign (a branch): its derivatives \
         cannot be written as straight-line code; leave `rhs_derivatives` to the tape"
    )]
    Branches,
}

/// The value, first and second derivative of `op` at `x`: the elementary functions'
/// partials for generated code (the tape's own, so generated and taped derivatives agree).
#[inline(always)]
pub fn unary(op: Unary, x: f64) -> (f64, f64, f64) {
    super::discrete::ops::unary(op, x)
}

/// The value of `op` at `(x, y)` and its partials `[x, y, xx, xy, yy]`, for generated
/// code.
#[inline(always)]
pub fn binary(op: Binary, x: f64, y: f64) -> (f64, [f64; 5]) {
    super::discrete::ops::binary(op, x, y)
}

/// `name` without its module paths (`a::b::Model<c::D>` -> `Model<D>`), so that the
/// generated text does not depend on the crate it was generated from.
fn short_type_name(name: &str) -> String {
    let mut out = String::new();
    let mut word = String::new();
    let mut chars = name.chars().peekable();
    while let Some(c) = chars.next() {
        if c == ':' && chars.peek() == Some(&':') {
            chars.next();
            word.clear();
        } else if c.is_alphanumeric() || c == '_' {
            word.push(c);
        } else {
            out.push_str(&word);
            word.clear();
            out.push(c);
        }
    }
    out.push_str(&word);
    out
}

/// The point the right-hand side is recorded at. Only the operations matter, not the
/// values; these avoid the special points of the elementary functions (0, 1, pi/2).
fn recording_point(n: usize) -> Vec<f64> {
    (0..n).map(|i| 0.3 + 0.17 * i as f64).collect()
}

/// `Err` unless `name` is a Rust identifier.
fn check_name(name: &str) -> Result<(), CodegenError> {
    let identifier = name
        .chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_alphanumeric() || c == '_')
        && name != "_";
    if identifier {
        Ok(())
    } else {
        Err(CodegenError::Name(name.to_string()))
    }
}

/// The function's body for `f` recorded symbolically, with `NP` parameters named
/// `parameters`: `Err` if it branched.
fn generated_body<const NX: usize, const NU: usize, const NP: usize>(
    f: impl FnOnce(&[Sym; NX], &[Sym; NU], &[Sym; NP]) -> [Sym; NX],
    jacobians: [&str; 2],
    parameters: [&str; NP],
) -> Result<(String, emit::Counts), CodegenError> {
    let z = recording_point(NX + NU + NP);
    let (graph, outputs) = record::record::<NX, NU, NP>(&z, f);
    if graph.inspected {
        return Err(CodegenError::Branches);
    }
    Ok(emit::body(&graph, &outputs, NX, NU, jacobians, &parameters))
}

/// The attributes every generated function carries: generated code is not written to be
/// read or linted, and `rustfmt` would spread it over thousands of lines.
const ATTRIBUTES: &str = "#[allow(clippy::all, unused, unused_parens)]\n#[rustfmt::skip]";

/// Rust source of `pub fn <name>(x: &[f64; NX], u: &[f64; NU], w: &[f64; NX]) ->
/// recede::model::RhsDerivatives<NX, NU>`: `model`'s right-hand side, its Jacobians and
/// the `w`-weighted Hessian, as straight-line code that needs only `recede` in scope.
///
/// `Err` for a name that is not an identifier, and for a right-hand side that branches on
/// its values ([`CodegenError::Branches`]).
pub fn rhs_derivatives_source<M, const NX: usize, const NU: usize>(
    model: &M,
    name: &str,
) -> Result<String, CodegenError>
where
    M: Dynamics<NX, NU>,
{
    check_name(name)?;
    let (body, counts) = generated_body::<NX, NU, 0>(|x, u, _| model.rhs(x, u), ["fx", "fu"], [])?;
    let model_name = short_type_name(std::any::type_name::<M>());
    let mut out = String::new();
    let _ = writeln!(
        out,
        "/// `{model_name}`'s right-hand side `f(x, u)`, its Jacobians and the `w`-weighted
/// Hessian of its components, for `Dynamics::rhs_derivatives`.
///
/// Generated by `recede::model::codegen::rhs_derivatives_source` ({} operations, {}
/// tangent entries, {} Hessian terms). Do not edit: regenerate after changing the model,
/// whose parameters are written in as constants.
{ATTRIBUTES}
pub fn {name}(x: &[f64; {NX}], u: &[f64; {NU}], w: &[f64; {NX}]) -> ::recede::model::RhsDerivatives<{NX}, {NU}> {{
    use ::recede::model::codegen::{{binary, unary, Binary, Unary}};
    let mut d = ::recede::model::RhsDerivatives::<{NX}, {NU}>::zeros();",
        counts.operations, counts.tangent_entries, counts.hessian_terms
    );
    out.push_str(&body);
    out.push_str("    d\n}\n");
    Ok(out)
}

/// Rust source of `pub fn <name>(dt: f64, integrator: recede::model::Integrator, x: &[f64;
/// NX], u: &[f64; NU], w: &[f64; NX]) -> Option<recede::model::StepDerivatives<NX, NU>>`:
/// the discrete step of `model` by `integrator` over the sample time `dt` (the rule's
/// stages around the right-hand side), its Jacobians and the `w`-weighted Hessian, as
/// straight-line code for [`Dynamics::step_derivatives`].
///
/// Generating the step rather than the right-hand side lets the compiler see through the
/// stages: RK4's four evaluations and their propagation become one program with only its
/// nonzero paths, about twice as fast as [`rhs_derivatives_source`]'s code chained through
/// the stages on the cart pendulum. The sample time stays an input; the rule is written in,
/// so the function returns `None` for any other `integrator`.
///
/// `Err` for a name that is not an identifier, and for a right-hand side that branches on
/// its values ([`CodegenError::Branches`]).
pub fn step_derivatives_source<M, const NX: usize, const NU: usize>(
    model: &M,
    integrator: Integrator,
    name: &str,
) -> Result<String, CodegenError>
where
    M: Dynamics<NX, NU>,
{
    check_name(name)?;
    let (body, counts) = generated_body::<NX, NU, 1>(
        |x, u, p| integrate(model, integrator, p[0], x, u),
        ["a", "b"],
        ["dt"],
    )?;
    let model_name = short_type_name(std::any::type_name::<M>());
    let mut out = String::new();
    let _ = writeln!(
        out,
        "/// `{model_name}`'s discrete step `F(x, u)` over `dt` by `{integrator:?}`, its Jacobians and
/// the `w`-weighted Hessian of its components, for `Dynamics::step_derivatives`; `None` for
/// any other rule.
///
/// Generated by `recede::model::codegen::step_derivatives_source` ({} operations, {}
/// tangent entries, {} Hessian terms). Do not edit: regenerate after changing the model,
/// whose parameters are written in as constants.
{ATTRIBUTES}
pub fn {name}(dt: f64, integrator: ::recede::model::Integrator, x: &[f64; {NX}], u: &[f64; {NU}], w: &[f64; {NX}]) -> Option<::recede::model::StepDerivatives<{NX}, {NU}>> {{
    use ::recede::model::codegen::{{binary, unary, Binary, Unary}};
    if integrator != ::recede::model::Integrator::{integrator:?} {{
        return None;
    }}
    let mut d = ::recede::model::StepDerivatives::<{NX}, {NU}>::zeros();",
        counts.operations, counts.tangent_entries, counts.hessian_terms
    );
    out.push_str(&body);
    out.push_str("    Some(d)\n}\n");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_lose_their_paths() {
        assert_eq!(short_type_name("a::b::Model"), "Model");
        assert_eq!(short_type_name("a::Model<b::c::D, 3>"), "Model<D, 3>");
        assert_eq!(short_type_name("Plain"), "Plain");
    }
}
