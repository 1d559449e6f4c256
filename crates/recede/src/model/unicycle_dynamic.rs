use super::{Dynamics, PlanarPose, RhsDerivatives, Scalar};
use nalgebra::{SMatrix, SVector};

/// A differential-drive robot at acceleration level: state `[px, py, theta, v, omega]`,
/// control `[a, alpha]` (linear and angular acceleration),
///
/// `f(x, u) = [v cos(theta), v sin(theta), omega, a, alpha]`.
///
/// Acceleration limits are control bounds; speed and turn-rate limits are state bounds on
/// `v` and `omega`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UnicycleDynamic;

impl Dynamics<5, 2> for UnicycleDynamic {
    #[inline]
    fn rhs<S: Scalar>(&self, x: &[S; 5], u: &[S; 2]) -> [S; 5] {
        let (sin, cos) = x[2].sin_cos();
        [x[3] * cos, x[3] * sin, x[4], u[0], u[1]]
    }

    fn rhs_derivatives(
        &self,
        x: &[f64; 5],
        u: &[f64; 2],
        w: &[f64; 5],
    ) -> Option<RhsDerivatives<5, 2>> {
        let (s, c) = x[2].sin_cos();
        let v = x[3];
        let mut fx = SMatrix::<f64, 5, 5>::zeros();
        fx[(0, 2)] = -v * s;
        fx[(0, 3)] = c;
        fx[(1, 2)] = v * c;
        fx[(1, 3)] = s;
        fx[(2, 4)] = 1.0;
        let mut fu = SMatrix::<f64, 5, 2>::zeros();
        fu[(3, 0)] = 1.0;
        fu[(4, 1)] = 1.0;
        let mut hxx = SMatrix::<f64, 5, 5>::zeros();
        hxx[(2, 2)] = -v * (w[0] * c + w[1] * s);
        let mixed = -w[0] * s + w[1] * c;
        hxx[(2, 3)] = mixed;
        hxx[(3, 2)] = mixed;
        Some(RhsDerivatives {
            f: SVector::<f64, 5>::from([v * c, v * s, x[4], u[0], u[1]]),
            fx,
            fu,
            hxx,
            hux: SMatrix::zeros(),
            huu: SMatrix::zeros(),
        })
    }

    fn angle_states(&self) -> [bool; 5] {
        [false, false, true, false, false]
    }

    fn state_names(&self) -> Vec<String> {
        ["px", "py", "theta", "v", "omega"]
            .map(String::from)
            .to_vec()
    }

    fn control_names(&self) -> Vec<String> {
        ["a", "alpha"].map(String::from).to_vec()
    }

    fn planar_pose(&self) -> Option<PlanarPose> {
        Some(PlanarPose {
            x: 0,
            y: 1,
            heading: Some(2),
        })
    }
}
