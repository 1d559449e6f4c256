//! [`EquationOutputs`] as a [`Measurement`] of any state dimension, so an equation sensor
//! joins a [`SensorSuite`](super::SensorSuite) like a built-in one.

use crate::model::equations::EquationOutputs;
use crate::model::{Measurement, OutputSink, Scalar, WeightedOutputSink};
use nalgebra::SMatrix;

impl<const NX: usize> Measurement<NX> for EquationOutputs {
    fn outputs(&self) -> usize {
        self.num_outputs()
    }

    #[inline]
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        EquationOutputs::outputs(self, x, y);
    }

    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        self.output_derivatives(x, sink)
    }

    fn measure_weighted(
        &self,
        x: &[f64; NX],
        weigh: &mut WeightedOutputSink<'_, NX>,
        hessian: &mut SMatrix<f64, NX, NX>,
    ) -> bool {
        self.output_weighted(x, weigh, hessian)
    }

    fn angle_outputs(&self, out: &mut [bool]) {
        out.copy_from_slice(EquationOutputs::angle_outputs(self));
    }

    fn output_names(&self) -> Vec<String> {
        self.output_names().to_vec()
    }
}
