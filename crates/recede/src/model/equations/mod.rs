//! Models and sensors written as equations (text), parsed once into a flat tape that is
//! evaluated generically over [`Scalar`](crate::model::Scalar): the solver's dual numbers
//! differentiate it exactly, through the same automatic-differentiation path as a model
//! written in Rust. No code generation and no compiler at run time.
//!
//! A model's whole Euler and RK4 steps (or its `next` map) are also recorded once, when the
//! model is built, as step programs ([`crate::model::codegen::StepProgram`]): the sparse
//! derivative program that generated code would be, kept as index lists and run at every
//! point. The solver's step derivatives come from them, about 1.6x faster than recording
//! the equations on the tape at every point on the cart pendulum's swing-up. Equations
//! that branch on their values (`min`, `max`) have no program and stay on the tape; `abs`
//! is an operation of its own (slope -1 or 1), so it does not branch.
//!
//! # Grammar
//!
//! Numbers (`2`, `0.5`, `.5`, `1e-3`), names, `+ - * /`, powers `^` or `**` (right
//! associative: `2^3^2 = 2^9`; `-x^2 = -(x^2)`), unary minus, parentheses and the functions
//! `sin cos tan asin acos atan atan2 sinh cosh tanh exp log sqrt abs min max pow hypot`
//! (`ln` is `log`), with the constants `pi` and `e`. Names are the declared states,
//! controls and parameters; a parameter is a fixed number, folded into the tape.
//!
//! # The tape
//!
//! A flat list of scalar operations over a small register file: subexpressions of
//! constants and parameters are folded, common subexpressions are shared, integer powers
//! use `powi` (exact for negative bases), and a register is reused once its value is dead.
//! Evaluation keeps the register file on the stack (up to 64 registers): no allocation.
//! `min` and `max` pick a branch by the real part (their derivative is the picked
//! branch's), `abs` takes the sign of the real part; a non-integer power of a negative number is NaN, as in Rust.
//!
//! # Why a parser of our own
//!
//! The maintained expression crates were checked for a fit: `evalexpr` is AGPL-3.0 from
//! version 12 (recede is MIT/Apache-2.0) and evaluates to its own `Value` type; `meval`
//! (last release 2019) and `fasteval` (2020) are unmaintained and evaluate `f64` only;
//! `exmex` (MIT/Apache-2.0) is generic, but its expression type is fixed to one number type
//! when parsing, so it would need one parse, one operator table and one flattened
//! expression per dual-number type the solver uses (five), and it differentiates
//! symbolically on its own rather than through num-dual. The grammar above is about 300
//! lines of Pratt parser here, errors name the equation and the column, and the tape is
//! shaped for dual numbers (constant operands multiply without a dual-by-dual product).
//!
//! # Errors
//!
//! [`EquationError`] names the equation and the 1-based column, e.g.
//! `rhs[2] ("v*tan(delta)/L"), column 14: unknown symbol 'L'`.
//!
//! # Example: the pendulum on a cart
//!
//! The acados getting-started model (cart mass M = 1, pole mass m = 0.1, g = 9.81,
//! pole length l = 0.8), state `[x, theta, v, omega]`, input the force `F`:
//!
//! ```
//! use recede::model::equations::{EquationDynamics, EquationModelSpec, Equations};
//! use recede::model::Dynamics;
//!
//! let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
//! let spec = EquationModelSpec {
//!     states: names(&["x", "theta", "v", "omega"]),
//!     controls: names(&["F"]),
//!     parameters: vec![
//!         ("M".into(), 1.0),
//!         ("m".into(), 0.1),
//!         ("g".into(), 9.81),
//!         ("l".into(), 0.8),
//!     ],
//!     equations: Equations::Rhs(names(&[
//!         "v",
//!         "omega",
//!         "(-m*l*sin(theta)*omega^2 + m*g*cos(theta)*sin(theta) + F) / (M + m - m*cos(theta)^2)",
//!         "(-m*l*cos(theta)*sin(theta)*omega^2 + F*cos(theta) + (M + m)*g*sin(theta)) \
//!          / (l*(M + m - m*cos(theta)^2))",
//!     ])),
//!     angles: names(&["theta"]),
//!     pose: None,
//! };
//! let pendulum = EquationDynamics::<4, 1>::new(&spec)?;
//! // Upright (theta = 0) at rest and unforced: an (unstable) equilibrium.
//! assert_eq!(pendulum.rhs(&[0.0, 0.0, 0.0, 0.0], &[0.0]), [0.0; 4]);
//! // A push accelerates the cart by F / M.
//! assert_eq!(pendulum.rhs(&[0.0, 0.0, 0.0, 0.0], &[2.0])[2], 2.0);
//! # Ok::<(), recede::model::equations::EquationError>(())
//! ```

mod error;
mod lower;
mod model;
mod outputs;
mod parser;
mod tape;

pub use error::{EquationError, Location};
pub use model::{
    EquationDynamics, EquationMap, EquationModel, EquationModelSpec, EquationStep, Equations,
    PoseSpec,
};
pub use outputs::{EquationMeasurement, EquationOutputSpec, EquationOutputs};
pub use tape::Tape;
