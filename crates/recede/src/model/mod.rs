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
pub mod codegen;
mod discrete;
pub mod equations;
mod sensors;
mod step;

pub use angle::wrap_angle;
pub use discrete::{Discretized, Integrator, StepDerivatives};
pub use sensors::{Heading, PositionFix, RangeBearing, Sensor, SensorSuite};
pub use step::{step_jacobians, StepModel};

/// The built-in models that scenario files name, one entry each:
///
/// ```text
/// /// doc of the scenario's ModelConfig variant
/// file::Type = "toml kind" [NX, NU] { numeric parameters, each with its doc },
/// ```
///
/// The entry declares the module `file` (this folder's `file.rs`) and re-exports `Type`; the
/// scenario derives from it the `ModelConfig` variant `Type { parameters }` (TOML
/// `[model] kind = "toml kind"` with one `f64` field per parameter), its names, the checks
/// of its parameters and its monomorphised loop. A type without parameters implements
/// `Default`; one with parameters implements [`FromParameters`] (the values in entry order).
///
/// Expands to `$callback! { ($args) <the entries> }`: the way other modules iterate the list.
macro_rules! builtin_models {
    ($callback:ident!($($args:tt)*)) => {
        $callback! { ($($args)*)
            /// The seed's unicycle: states `[px, py, theta]`, controls `[v, omega]`.
            unicycle::Unicycle = "unicycle" [3, 2] {},
            /// A kinematic car: states `[px, py, theta, delta]`, controls `[v, delta_rate]`.
            bicycle::Bicycle = "bicycle" [4, 2] {
                /// Distance between the axles, m (`> 0`).
                wheelbase
            },
            /// A differential drive at acceleration level: states `[px, py, theta, v, omega]`,
            /// controls `[a, alpha]`.
            unicycle_dynamic::UnicycleDynamic = "unicycle_dynamic" [5, 2] {},
        }
    };
}
pub(crate) use builtin_models;

/// Declares each built-in model's module and re-exports its type.
macro_rules! declare_models {
    (() $($(#[$doc:meta])* $file:ident::$ty:ident = $kind:literal [$nx:literal, $nu:literal]
        { $($(#[$pdoc:meta])* $p:ident),* }),* $(,)?) => {
        $(
            mod $file;
            pub use $file::$ty;
        )*
    };
}
builtin_models!(declare_models!());

/// A built-in model with numeric parameters (an entry of the crate's `builtin_models!` list
/// in this file): built from the values
/// of its `[model]` table, in the order its entry lists them.
pub trait FromParameters: Sized {
    /// The model for `values` (already checked by [`FromParameters::check_parameters`]
    /// when they come from a validated scenario).
    fn from_parameters(values: &[f64]) -> Self;

    /// Checks `values`: `Err((index, reason))` names the first bad one. Accepts anything
    /// unless overridden.
    fn check_parameters(_values: &[f64]) -> Result<(), (usize, String)> {
        Ok(())
    }
}

use nalgebra::{SMatrix, SVector};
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

/// Hand-written derivatives of a right-hand side at one point (see
/// [`Dynamics::rhs_derivatives`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RhsDerivatives<const NX: usize, const NU: usize> {
    /// `f(x, u)`.
    pub f: SVector<f64, NX>,
    /// `df/dx`.
    pub fx: SMatrix<f64, NX, NX>,
    /// `df/du`.
    pub fu: SMatrix<f64, NX, NU>,
    /// `sum_i w_i d2 f_i / dx2` for the given weights `w`.
    pub hxx: SMatrix<f64, NX, NX>,
    /// `sum_i w_i d2 f_i / du dx` (control rows, state columns).
    pub hux: SMatrix<f64, NU, NX>,
    /// `sum_i w_i d2 f_i / du2`.
    pub huu: SMatrix<f64, NU, NU>,
}

impl<const NX: usize, const NU: usize> RhsDerivatives<NX, NU> {
    /// All zeros: the start of derivatives filled entry by entry (as generated code does).
    #[inline]
    pub fn zeros() -> Self {
        Self {
            f: SVector::zeros(),
            fx: SMatrix::zeros(),
            fu: SMatrix::zeros(),
            hxx: SMatrix::zeros(),
            hux: SMatrix::zeros(),
            huu: SMatrix::zeros(),
        }
    }
}

/// Continuous-time dynamics `xdot = f(x, u)` with `NX` states and `NU` controls.
pub trait Dynamics<const NX: usize, const NU: usize> {
    /// The right-hand side `f(x, u)`.
    fn rhs<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX];

    /// Optional hand-written derivatives: `f`, its Jacobians and the `w`-weighted sum of
    /// its component Hessians at `(x, u)`. The default, `None`, lets the solver use
    /// automatic differentiation of [`Dynamics::rhs`], which is what a new model should do;
    /// a model whose derivatives are short to write out can supply them for speed (the
    /// built-in unicycle does, and its tests check them against automatic
    /// differentiation).
    fn rhs_derivatives(
        &self,
        _x: &[f64; NX],
        _u: &[f64; NU],
        _w: &[f64; NX],
    ) -> Option<RhsDerivatives<NX, NU>> {
        None
    }

    /// Optional derivatives of the whole discrete step over sample time `dt` by
    /// `integrator`: `F(x, u)`, its Jacobians and the `w`-weighted Hessian of its
    /// components. The solver asks for them before [`Dynamics::rhs_derivatives`]; the
    /// default, `None`, leaves the step to the right-hand side's derivatives.
    ///
    /// Code written by [`codegen::step_derivatives_source`] for one rule takes any sample
    /// time and returns `None` for the other rule.
    fn step_derivatives(
        &self,
        _dt: f64,
        _integrator: Integrator,
        _x: &[f64; NX],
        _u: &[f64; NU],
        _w: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NU>> {
        None
    }

    /// Which state components are angles (their errors are wrapped to (-pi, pi]).
    fn angle_states(&self) -> [bool; NX] {
        [false; NX]
    }

    /// The states' names, used for record columns (`truth_<name>`, `est_<name>`) and
    /// figure labels. The default is `x0`, `x1`, ...
    fn state_names(&self) -> Vec<String> {
        (0..NX).map(|i| format!("x{i}")).collect()
    }

    /// The controls' names, used for record columns (`<name>_cmd`) and figure labels. The
    /// default is `u0`, `u1`, ...
    fn control_names(&self) -> Vec<String> {
        (0..NU).map(|i| format!("u{i}")).collect()
    }

    /// Where the robot's position (and heading) sit in the state, for the path figure and
    /// the animation. `None` (the default) means the model has no planar pose.
    fn planar_pose(&self) -> Option<PlanarPose> {
        None
    }
}

/// The indices of a model's planar position and heading in its state vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanarPose {
    /// Index of the x coordinate.
    pub x: usize,
    /// Index of the y coordinate.
    pub y: usize,
    /// Index of the heading (radians, counter-clockwise from the x axis), if the state has
    /// one.
    pub heading: Option<usize>,
}

/// Receives the hand-written derivatives of one output at a time (see
/// [`Measurement::measure_derivatives`]): the output index, its value `h_i(x)`, its
/// gradient and its Hessian.
pub type OutputSink<'a, const NX: usize> =
    dyn FnMut(usize, f64, &SVector<f64, NX>, &SMatrix<f64, NX, NX>) + 'a;

/// Receives one output's value `h_i(x)` and gradient at a time (see
/// [`Measurement::measure_weighted`]) and returns the weight of that output's Hessian in
/// the sum.
pub type WeightedOutputSink<'a, const NX: usize> =
    dyn FnMut(usize, f64, &SVector<f64, NX>) -> f64 + 'a;

/// A measurement `y = h(x)` of a state with `NX` components; the number of outputs is known
/// at run time ([`Measurement::outputs`]), so that sensors compose into a list
/// ([`SensorSuite`]).
///
/// Every slice argument has exactly [`Measurement::outputs`] entries.
pub trait Measurement<const NX: usize> {
    /// The number of outputs `NY`.
    fn outputs(&self) -> usize;

    /// The noise-free measurement of state `x`, written into `y`.
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]);

    /// The measurement the simulated sensor produces for the ground truth `x` (noise
    /// aside). The default is [`Measurement::measure_into`]; a sensor whose model carries a
    /// solver guard (the range-bearing sensor's smoothing near zero range) returns the
    /// physical value instead.
    fn simulate_into(&self, x: &[f64; NX], y: &mut [f64]) {
        self.measure_into(x, y);
    }

    /// Optional hand-written derivatives: calls `sink(i, h_i, grad h_i, hess h_i)` once for
    /// every output `i` and returns `true`. The default, `false`, lets the solver
    /// differentiate [`Measurement::measure_into`] automatically; the built-in sensors
    /// supply them for speed (checked against automatic differentiation in their tests).
    fn measure_derivatives(&self, _x: &[f64; NX], _sink: &mut OutputSink<'_, NX>) -> bool {
        false
    }

    /// Optional derivatives for a cost that needs the outputs' Hessians only as one
    /// weighted sum, with weights that depend on the values (a least-squares estimator's
    /// `sum_i -2 w_i r_i hess h_i`): calls `weigh(i, h_i, grad h_i)` once for every output
    /// `i`, in order, adds `sum_i c_i hess h_i` into `hessian`, `c_i` being what `weigh`
    /// returned, and returns `true`.
    ///
    /// The default sums [`Measurement::measure_derivatives`]'s Hessians (and is `false`
    /// when that is); a sensor that can sweep all its outputs' second derivatives at once
    /// overrides it (an equation sensor's program does: one reverse sweep seeded with the
    /// weights, instead of one per output).
    fn measure_weighted(
        &self,
        x: &[f64; NX],
        weigh: &mut WeightedOutputSink<'_, NX>,
        hessian: &mut SMatrix<f64, NX, NX>,
    ) -> bool {
        self.measure_derivatives(x, &mut |i, h, grad, hess| {
            let c = weigh(i, h, grad);
            if c != 0.0 {
                *hessian += hess * c;
            }
        })
    }

    /// Which outputs are angles (residuals `y - h(x)` are wrapped to (-pi, pi]), written
    /// into `out`. The default: none.
    fn angle_outputs(&self, out: &mut [bool]) {
        out.fill(false);
    }

    /// The outputs' names, used for record columns (`<name>_meas`) and figure labels. The
    /// default is `y0`, `y1`, ...
    fn output_names(&self) -> Vec<String> {
        (0..self.outputs()).map(|i| format!("y{i}")).collect()
    }

    /// The names of the noise channels, one per output, used as noise CSV columns. The
    /// default is `d<output name>`.
    fn noise_names(&self) -> Vec<String> {
        self.output_names()
            .into_iter()
            .map(|n| format!("d{n}"))
            .collect()
    }

    /// Which outputs of a received measurement `y` carry information, written into `out`.
    ///
    /// Outputs flagged `false` are masked by estimators (for example the bearing taken at
    /// (almost) zero range, which has no value). The default trusts every output.
    fn informative(&self, _y: &[f64], out: &mut [bool]) {
        out.fill(true);
    }

    /// A planar position `[px, py]` implied by the measurement `y` alone (with the
    /// informative flags `informative`), when the sensor can tell: an estimator's first
    /// guess. The default: `None`.
    fn position_hint(&self, _y: &[f64], _informative: &[bool]) -> Option<[f64; 2]> {
        None
    }
}

/// The measurement `h(x)` as a new vector (a convenience over
/// [`Measurement::measure_into`]).
pub fn measure<S: Scalar, H: Measurement<NX> + ?Sized, const NX: usize>(
    sensor: &H,
    x: &[S; NX],
) -> Vec<S> {
    let mut y = vec![S::from(0.0); sensor.outputs()];
    sensor.measure_into(x, &mut y);
    y
}

/// The informative flags of `y` as a new vector (see [`Measurement::informative`]).
pub fn informative<H: Measurement<NX> + ?Sized, const NX: usize>(
    sensor: &H,
    y: &[f64],
) -> Vec<bool> {
    let mut out = vec![true; sensor.outputs()];
    sensor.informative(y, &mut out);
    out
}

/// The angle flags of a sensor's outputs as a new vector (see
/// [`Measurement::angle_outputs`]).
pub fn angle_outputs<H: Measurement<NX> + ?Sized, const NX: usize>(sensor: &H) -> Vec<bool> {
    let mut out = vec![false; sensor.outputs()];
    sensor.angle_outputs(&mut out);
    out
}
