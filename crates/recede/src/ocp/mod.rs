//! Multiple-shooting optimal-control problems: the problem class the solver exploits.
//!
//! Stages `k = 0..N` carry a state `x_k`; stages `k < N` also a control `u_k`:
//!
//! ```text
//! min  sum_{k<N} l_k(x_k, u_k) + l_N(x_N)
//! s.t. x_{k+1} = F_k(x_k, u_k)          k = 0..N-1
//!      x_0 = xhat                       (when the first state is fixed)
//!      lower <= x_k, u_k <= upper       (box bounds, infinite allowed)
//!      g_k(x_k, u_k) <= 0               (nonlinear path constraints)
//! ```
//!
//! [`Ocp`] is the trait the solver consumes. [`TrackingOcp`] (the MPC problem) and
//! [`EstimationOcp`] (the MHE problem) are the built-in instances; a user with a different
//! cost implements [`Ocp`] directly.

mod estimation;
mod obstacle;
mod tracking;

pub use estimation::{EstimationOcp, ProblemDataError};
pub use obstacle::CircleObstacle;
pub use tracking::TrackingOcp;

use crate::model::Scalar;
use nalgebra::{SMatrix, SVector};

/// The largest number of path constraints one stage may carry.
pub const MAX_PATH_CONSTRAINTS: usize = 16;

/// Box bounds on a vector of `N` components; `-inf`/`+inf` mean unbounded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds<const N: usize> {
    /// Lower bounds.
    pub lower: [f64; N],
    /// Upper bounds.
    pub upper: [f64; N],
}

impl<const N: usize> Bounds<N> {
    /// No bounds at all.
    pub fn free() -> Self {
        Self {
            lower: [f64::NEG_INFINITY; N],
            upper: [f64::INFINITY; N],
        }
    }

    /// Bounds from lower and upper arrays.
    pub fn new(lower: [f64; N], upper: [f64; N]) -> Self {
        Self { lower, upper }
    }

    /// Whether `x` lies within the bounds (inclusive).
    pub fn contains(&self, x: &[f64; N]) -> bool {
        (0..N).all(|i| x[i] >= self.lower[i] && x[i] <= self.upper[i])
    }
}

/// The Gauss-Newton Hessian blocks of one stage cost, filled by [`Ocp::gauss_newton_stage`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageHessian<const NX: usize, const NU: usize> {
    /// Second derivative with respect to the state.
    pub xx: SMatrix<f64, NX, NX>,
    /// Mixed second derivative (control rows, state columns).
    pub ux: SMatrix<f64, NU, NX>,
    /// Second derivative with respect to the control.
    pub uu: SMatrix<f64, NU, NU>,
}

impl<const NX: usize, const NU: usize> Default for StageHessian<NX, NU> {
    fn default() -> Self {
        Self {
            xx: SMatrix::zeros(),
            ux: SMatrix::zeros(),
            uu: SMatrix::zeros(),
        }
    }
}

/// Value, gradient and Hessian of one stage cost, filled by
/// [`Ocp::stage_cost_derivatives`] when a problem computes them itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostDerivatives<const NX: usize, const NU: usize> {
    /// The cost value.
    pub value: f64,
    /// Gradient with respect to the state.
    pub grad_x: SVector<f64, NX>,
    /// Gradient with respect to the control (zero at the terminal stage).
    pub grad_u: SVector<f64, NU>,
    /// The exact Hessian.
    pub hessian: StageHessian<NX, NU>,
}

impl<const NX: usize, const NU: usize> Default for CostDerivatives<NX, NU> {
    fn default() -> Self {
        Self {
            value: 0.0,
            grad_x: SVector::zeros(),
            grad_u: SVector::zeros(),
            hessian: StageHessian::default(),
        }
    }
}

/// A multiple-shooting optimal-control problem with `NX` states and `NU` controls.
///
/// Every function is generic over [`Scalar`], so the solver obtains exact first and second
/// derivatives by evaluating it with dual numbers. Functions must be smooth where the
/// solver evaluates them and must not panic for finite inputs.
pub trait Ocp<const NX: usize, const NU: usize> {
    /// The number of control intervals N (stages `0..=N`).
    fn horizon(&self) -> usize;

    /// The fixed first state (MPC), or `None` when `x_0` is a free variable (MHE).
    fn fixed_initial_state(&self) -> Option<[f64; NX]>;

    /// The discrete dynamics `x_{k+1} = F_k(x_k, u_k)`.
    fn dynamics<S: Scalar>(&self, k: usize, x: &[S; NX], u: &[S; NU]) -> [S; NX];

    /// Hand-written derivatives of the dynamics at `(x, u)`: value, Jacobians and the
    /// `lam`-weighted Hessian. `None` (the default) lets the solver use automatic
    /// differentiation of [`Ocp::dynamics`].
    fn dynamics_derivatives(
        &self,
        _k: usize,
        _x: &[f64; NX],
        _u: &[f64; NU],
        _lam: &[f64; NX],
    ) -> Option<crate::model::StepDerivatives<NX, NU>> {
        None
    }

    /// The stage cost `l_k(x_k, u_k)`, `k < N`.
    fn stage_cost<S: Scalar>(&self, k: usize, x: &[S; NX], u: &[S; NU]) -> S;

    /// The terminal cost `l_N(x_N)`.
    fn terminal_cost<S: Scalar>(&self, x: &[S; NX]) -> S;

    /// Bounds on `x_k`, `k = 0..=N` (ignored for a fixed `x_0`).
    fn state_bounds(&self, k: usize) -> Bounds<NX>;

    /// Bounds on `u_k`, `k < N`.
    fn control_bounds(&self, k: usize) -> Bounds<NU>;

    /// The number of path constraints per stage (the same at every stage, at most
    /// [`MAX_PATH_CONSTRAINTS`]).
    fn num_path_constraints(&self) -> usize {
        0
    }

    /// The path constraints `g_k(x_k, u_k) <= 0` written into `out`
    /// (`u` is `None` at the terminal stage `k = N`).
    fn path_constraints<S: Scalar>(
        &self,
        _k: usize,
        _x: &[S; NX],
        _u: Option<&[S; NU]>,
        _out: &mut [S],
    ) {
    }

    /// A Gauss-Newton Hessian of the stage cost at `(x, u)`, for least-squares costs.
    ///
    /// Return `false` (the default) when the cost has no least-squares structure; the solver
    /// then uses the exact Hessian of the cost even in Gauss-Newton mode.
    fn gauss_newton_stage(
        &self,
        _k: usize,
        _x: &[f64; NX],
        _u: &[f64; NU],
        _hessian: &mut StageHessian<NX, NU>,
    ) -> bool {
        false
    }

    /// The exact value, gradient and Hessian of `l_k` at `(x, u)`, for costs whose
    /// structure makes them cheap to compute directly (a quadratic tracking cost, a
    /// separable least-squares cost). They must agree with [`Ocp::stage_cost`]. Return
    /// `false` (the default) to let the solver differentiate `stage_cost` automatically.
    fn stage_cost_derivatives(
        &self,
        _k: usize,
        _x: &[f64; NX],
        _u: &[f64; NU],
        _out: &mut CostDerivatives<NX, NU>,
    ) -> bool {
        false
    }

    /// The same for the terminal cost (the control parts are ignored).
    fn terminal_cost_derivatives(
        &self,
        _x: &[f64; NX],
        _out: &mut CostDerivatives<NX, NU>,
    ) -> bool {
        false
    }

    /// A Gauss-Newton Hessian of the terminal cost; see [`Ocp::gauss_newton_stage`].
    fn gauss_newton_terminal(&self, _x: &[f64; NX], _hessian: &mut SMatrix<f64, NX, NX>) -> bool {
        false
    }
}

/// The weighted squared norm `sum_i w_i r_i^2` of a residual with diagonal weights.
#[inline]
pub(crate) fn weighted_sq<S: Scalar, const N: usize>(r: &[S; N], w: &[f64; N]) -> S {
    let mut acc = S::from(0.0);
    for i in 0..N {
        if w[i] != 0.0 {
            acc += r[i] * r[i] * w[i];
        }
    }
    acc
}
