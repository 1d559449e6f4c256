use super::{Dynamics, PlanarPose, RhsDerivatives, Scalar};
use nalgebra::{SMatrix, SVector};

/// A kinematic car (Ackermann steering, rear-axle reference point): state
/// `[px, py, theta, delta]` with the steering angle `delta`, control `[v, delta_rate]`,
///
/// `f(x, u) = [v cos(theta), v sin(theta), v tan(delta) / L, delta_rate]`
///
/// with the wheelbase `L`. Steering limits are state bounds on `delta`, steering-rate limits
/// control bounds; `tan(delta)` needs `|delta| < pi/2`, which any real steering bound keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bicycle {
    /// Distance between the axles `L` in metres (positive).
    pub wheelbase: f64,
}

impl Bicycle {
    /// A car with the given wheelbase in metres.
    pub fn new(wheelbase: f64) -> Self {
        Self { wheelbase }
    }
}

impl super::FromParameters for Bicycle {
    /// `[wheelbase]`.
    fn from_parameters(values: &[f64]) -> Self {
        Self::new(values[0])
    }

    fn check_parameters(values: &[f64]) -> Result<(), (usize, String)> {
        let w = values[0];
        if w.is_finite() && w > 0.0 {
            Ok(())
        } else {
            Err((0, format!("must be positive, got {w}")))
        }
    }
}

impl Default for Bicycle {
    /// A small robot car: wheelbase 0.3 m.
    fn default() -> Self {
        Self::new(0.3)
    }
}

impl Dynamics<4, 2> for Bicycle {
    #[inline]
    fn rhs<S: Scalar>(&self, x: &[S; 4], u: &[S; 2]) -> [S; 4] {
        let (sin, cos) = x[2].sin_cos();
        [
            u[0] * cos,
            u[0] * sin,
            u[0] * x[3].tan() / self.wheelbase,
            u[1],
        ]
    }

    fn rhs_derivatives(
        &self,
        x: &[f64; 4],
        u: &[f64; 2],
        w: &[f64; 4],
    ) -> Option<RhsDerivatives<4, 2>> {
        let (s, c) = x[2].sin_cos();
        let v = u[0];
        let inv_l = 1.0 / self.wheelbase;
        let tan = x[3].tan();
        let sec2 = 1.0 + tan * tan;
        let mut fx = SMatrix::<f64, 4, 4>::zeros();
        fx[(0, 2)] = -v * s;
        fx[(1, 2)] = v * c;
        fx[(2, 3)] = v * sec2 * inv_l;
        let mut fu = SMatrix::<f64, 4, 2>::zeros();
        fu[(0, 0)] = c;
        fu[(1, 0)] = s;
        fu[(2, 0)] = tan * inv_l;
        fu[(3, 1)] = 1.0;
        let mut hxx = SMatrix::<f64, 4, 4>::zeros();
        hxx[(2, 2)] = -v * (w[0] * c + w[1] * s);
        hxx[(3, 3)] = w[2] * 2.0 * v * sec2 * tan * inv_l;
        let mut hux = SMatrix::<f64, 2, 4>::zeros();
        hux[(0, 2)] = -w[0] * s + w[1] * c;
        hux[(0, 3)] = w[2] * sec2 * inv_l;
        Some(RhsDerivatives {
            f: SVector::<f64, 4>::new(v * c, v * s, v * tan * inv_l, u[1]),
            fx,
            fu,
            hxx,
            hux,
            huu: SMatrix::zeros(),
        })
    }

    fn angle_states(&self) -> [bool; 4] {
        // The steering angle is bounded well inside (-pi/2, pi/2): not wrapped.
        [false, false, true, false]
    }

    fn state_names(&self) -> Vec<String> {
        ["px", "py", "theta", "delta"].map(String::from).to_vec()
    }

    fn control_names(&self) -> Vec<String> {
        ["v", "delta_rate"].map(String::from).to_vec()
    }

    fn planar_pose(&self) -> Option<PlanarPose> {
        Some(PlanarPose {
            x: 0,
            y: 1,
            heading: Some(2),
        })
    }
}
