//! Discrete-time models: the map `x+ = F(x, u)` over one sample, whether it comes from
//! continuous dynamics ([`Discretized`]) or is given directly by the user.
//!
//! Every problem and the closed loop take any [`StepModel`]: the MPC's
//! [`crate::ocp::TrackingOcp`], the MHE ([`crate::ocp::MheProblem`],
//! [`crate::mhe::MovingHorizon`]), the EKF ([`crate::ekf::ExtendedKalman`]) and the plant of
//! [`crate::sim::ClosedLoop`]. Continuous dynamics enter as [`Discretized`]; a model that is
//! discrete by nature (a chemical reactor with an exact solution, a map learned from data,
//! `[model] next = [...]` in a scenario file) implements it directly, with no dummy sample
//! time or control:
//!
//! ```
//! use recede::model::{Scalar, StepModel};
//!
//! /// A decaying state with no control: x+ = 0.9 x.
//! struct Decay;
//! impl StepModel<1, 0> for Decay {
//!     fn step<S: Scalar>(&self, x: &[S; 1], _u: &[S; 0]) -> [S; 1] {
//!         [x[0] * 0.9]
//!     }
//! }
//! assert_eq!(Decay.step(&[2.0], &[]), [1.8]);
//! ```

use super::{Discretized, Dynamics, PlanarPose, Scalar, StepDerivatives};
use nalgebra::{SMatrix, SVector};
use num_dual::DualSVec64;

/// A discrete-time model `x+ = F(x, u)` with `NX` states and `NU` controls, generic over the
/// number type so that exact derivatives come from automatic differentiation.
pub trait StepModel<const NX: usize, const NU: usize> {
    /// The map `F(x, u)` over one sample.
    fn step<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX];

    /// Optional hand-written derivatives of `F` at `(x, u)` with the `w`-weighted Hessian;
    /// `None` (the default) lets the solver differentiate [`StepModel::step`].
    fn step_derivatives(
        &self,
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

    /// The states' names (record columns, figure labels); as [`Dynamics::state_names`].
    fn state_names(&self) -> Vec<String> {
        (0..NX).map(|i| format!("x{i}")).collect()
    }

    /// The controls' names (record columns, figure labels); as [`Dynamics::control_names`].
    fn control_names(&self) -> Vec<String> {
        (0..NU).map(|i| format!("u{i}")).collect()
    }

    /// Where the planar position (and heading) sit in the state; as
    /// [`Dynamics::planar_pose`].
    fn planar_pose(&self) -> Option<PlanarPose> {
        None
    }
}

impl<M: Dynamics<NX, NU>, const NX: usize, const NU: usize> StepModel<NX, NU> for Discretized<M> {
    #[inline]
    fn step<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX] {
        Discretized::step(self, x, u)
    }

    #[inline]
    fn step_derivatives(
        &self,
        x: &[f64; NX],
        u: &[f64; NU],
        w: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NU>> {
        Discretized::step_derivatives(self, x, u, w)
    }

    fn angle_states(&self) -> [bool; NX] {
        self.model.angle_states()
    }

    fn state_names(&self) -> Vec<String> {
        self.model.state_names()
    }

    fn control_names(&self) -> Vec<String> {
        self.model.control_names()
    }

    fn planar_pose(&self) -> Option<PlanarPose> {
        self.model.planar_pose()
    }
}

/// `F(x, u)` with its Jacobians `A = dF/dx` and `B = dF/du`, by forward-mode dual numbers.
pub fn step_jacobians<F: StepModel<NX, NU> + ?Sized, const NX: usize, const NU: usize>(
    model: &F,
    x: &[f64; NX],
    u: &[f64; NU],
) -> ([f64; NX], SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
    let xd: [DualSVec64<NX>; NX] =
        std::array::from_fn(|i| DualSVec64::<NX>::from_re(x[i]).derivative(i));
    let ud: [DualSVec64<NX>; NU] = std::array::from_fn(|i| DualSVec64::<NX>::from_re(u[i]));
    let fx = model.step(&xd, &ud);
    let mut a = SMatrix::<f64, NX, NX>::zeros();
    let mut next = [0.0; NX];
    for (i, fi) in fx.iter().enumerate() {
        next[i] = fi.re;
        let row: SVector<f64, NX> = fi.eps.unwrap_generic(nalgebra::Const::<NX>, nalgebra::U1);
        a.set_row(i, &row.transpose());
    }
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    if NU > 0 {
        let xc: [DualSVec64<NU>; NX] = std::array::from_fn(|i| DualSVec64::<NU>::from_re(x[i]));
        let uc: [DualSVec64<NU>; NU] =
            std::array::from_fn(|i| DualSVec64::<NU>::from_re(u[i]).derivative(i));
        let fu = model.step(&xc, &uc);
        for (i, fi) in fu.iter().enumerate() {
            let row: SVector<f64, NU> = fi.eps.unwrap_generic(nalgebra::Const::<NU>, nalgebra::U1);
            b.set_row(i, &row.transpose());
        }
    }
    (next, a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Integrator, Unicycle};

    #[test]
    fn jacobians_of_the_euler_unicycle_match_the_formula() {
        let d = Discretized::new(Unicycle, 0.1, Integrator::Euler);
        let (x, u) = ([1.0, 2.0, 0.3], [0.5, -0.2]);
        let (f, a, b) = step_jacobians(&d, &x, &u);
        assert_eq!(f, d.step(&x, &u));
        assert!((a[(0, 2)] + 0.1 * 0.5 * 0.3f64.sin()).abs() < 1e-15);
        assert!((a[(1, 2)] - 0.1 * 0.5 * 0.3f64.cos()).abs() < 1e-15);
        assert!((b[(0, 0)] - 0.1 * 0.3f64.cos()).abs() < 1e-15);
        assert!((b[(2, 1)] - 0.1).abs() < 1e-15);
        assert_eq!(a[(2, 2)], 1.0);
    }
}
