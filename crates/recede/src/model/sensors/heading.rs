use crate::model::{Measurement, OutputSink, Scalar};
use nalgebra::{SMatrix, SVector};

/// A heading sensor (compass or IMU yaw): `h(x) = theta`, the state component at
/// [`Heading::heading`], an angle (residuals wrapped to (-pi, pi]). Output `heading`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heading {
    /// The state index of the heading.
    pub heading: usize,
}

impl Default for Heading {
    fn default() -> Self {
        Self { heading: 2 }
    }
}

impl<const NX: usize> Measurement<NX> for Heading {
    fn outputs(&self) -> usize {
        1
    }

    #[inline]
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        y[0] = x[self.heading];
    }

    fn simulate_into(&self, x: &[f64; NX], y: &mut [f64]) {
        // A compass reads a wrapped angle.
        y[0] = crate::model::wrap_angle(x[self.heading]);
    }

    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        let mut g = SVector::<f64, NX>::zeros();
        g[self.heading] = 1.0;
        sink(0, x[self.heading], &g, &SMatrix::zeros());
        true
    }

    fn angle_outputs(&self, out: &mut [bool]) {
        out.fill(true);
    }

    fn output_names(&self) -> Vec<String> {
        vec!["heading".into()]
    }

    fn informative(&self, y: &[f64], out: &mut [bool]) {
        out[0] = y[0].is_finite();
    }
}
