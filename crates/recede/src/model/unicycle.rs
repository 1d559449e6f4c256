use super::{Dynamics, PlanarPose, RhsDerivatives, Scalar};
use nalgebra::{SMatrix, SVector};

/// The unicycle (differential-drive) robot: state `[px, py, theta]`, control `[v, omega]`,
/// `f(x, u) = [v cos(theta), v sin(theta), omega]`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Unicycle;

impl Dynamics<3, 2> for Unicycle {
    #[inline]
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        let (sin, cos) = x[2].sin_cos();
        [u[0] * cos, u[0] * sin, u[1]]
    }

    fn rhs_derivatives(
        &self,
        x: &[f64; 3],
        u: &[f64; 2],
        w: &[f64; 3],
    ) -> Option<RhsDerivatives<3, 2>> {
        let (s, c) = x[2].sin_cos();
        let v = u[0];
        let mut fx = SMatrix::<f64, 3, 3>::zeros();
        fx[(0, 2)] = -v * s;
        fx[(1, 2)] = v * c;
        let fu = SMatrix::<f64, 3, 2>::new(c, 0.0, s, 0.0, 0.0, 1.0);
        let mut hxx = SMatrix::<f64, 3, 3>::zeros();
        hxx[(2, 2)] = -v * (w[0] * c + w[1] * s);
        let mut hux = SMatrix::<f64, 2, 3>::zeros();
        hux[(0, 2)] = -w[0] * s + w[1] * c;
        Some(RhsDerivatives {
            f: SVector::<f64, 3>::new(v * c, v * s, u[1]),
            fx,
            fu,
            hxx,
            hux,
            huu: SMatrix::zeros(),
        })
    }

    fn angle_states(&self) -> [bool; 3] {
        [false, false, true]
    }

    fn state_names(&self) -> Vec<String> {
        ["px", "py", "theta"].map(String::from).to_vec()
    }

    fn control_names(&self) -> Vec<String> {
        ["v", "omega"].map(String::from).to_vec()
    }

    fn planar_pose(&self) -> Option<PlanarPose> {
        Some(PlanarPose {
            x: 0,
            y: 1,
            heading: Some(2),
        })
    }
}
