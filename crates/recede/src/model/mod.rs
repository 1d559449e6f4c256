//! Models: continuous dynamics `f(x, u)` and measurements `h(x)`, written once and generic
//! over the number type so that exact derivatives come from automatic differentiation.
//!
//! A model is evaluated with `f64` for simulation and with num-dual's dual numbers inside
//! the solver; the user never writes a derivative.
//!
//! ```
//! use recede::model::{Dynamics, Scalar};
//!
//! /// A double integrator: position and velocity driven by an acceleration.
//! struct DoubleIntegrator;
//!
//! impl Dynamics<2, 1> for DoubleIntegrator {
//!     fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
//!         [x[1], u[0]]
//!     }
//! }
//!
//! let xdot = DoubleIntegrator.rhs(&[0.0, 2.0], &[-1.0]);
//! assert_eq!(xdot, [2.0, -1.0]);
//! ```

mod angle;
mod discrete;
mod range_bearing;
mod unicycle;

pub use angle::wrap_angle;
pub use discrete::{Discretized, Integrator};
pub use range_bearing::RangeBearing;
pub use unicycle::Unicycle;

use num_dual::DualNum;

/// The number type a model is evaluated with: `f64`, or a dual number over `f64`.
///
/// Blanket-implemented; model code only names it as a bound.
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync {}

impl<T: DualNum<Primitive = f64> + Copy + Send + Sync> Scalar for T {}

/// Lifts a plain number into any [`Scalar`] (a constant, with zero derivative).
#[inline]
pub fn lift<S: Scalar>(value: f64) -> S {
    S::from(value)
}

/// Continuous-time dynamics `xdot = f(x, u)` with `NX` states and `NU` controls.
pub trait Dynamics<const NX: usize, const NU: usize> {
    /// The right-hand side `f(x, u)`.
    fn rhs<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX];

    /// Which state components are angles (their errors are wrapped to (-pi, pi]).
    fn angle_states(&self) -> [bool; NX] {
        [false; NX]
    }
}

/// A measurement `y = h(x)` with `NY` outputs.
pub trait Measurement<const NX: usize, const NY: usize> {
    /// The noise-free measurement of state `x`.
    fn measure<S: Scalar>(&self, x: &[S; NX]) -> [S; NY];

    /// Which outputs are angles (residuals `y - h(x)` are wrapped to (-pi, pi]).
    fn angle_outputs(&self) -> [bool; NY] {
        [false; NY]
    }

    /// Which outputs of a received measurement `y` carry information.
    ///
    /// Outputs flagged `false` are masked by estimators (for example the bearing taken at
    /// (almost) zero range, which has no value). The default trusts every output.
    fn informative(&self, _y: &[f64; NY]) -> [bool; NY] {
        [true; NY]
    }
}
