use super::{Dynamics, Scalar};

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

    fn angle_states(&self) -> [bool; 3] {
        [false, false, true]
    }
}
