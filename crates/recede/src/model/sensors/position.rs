use crate::model::{Measurement, OutputSink, Scalar};
use nalgebra::{SMatrix, SVector};

/// A position fix (GNSS-like): `h(x) = [px, py]`, the state components at
/// [`PositionFix::position`] (the model's planar pose). Outputs `pos_x`, `pos_y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PositionFix {
    /// The state indices of the planar position `[px, py]`.
    pub position: [usize; 2],
}

impl Default for PositionFix {
    fn default() -> Self {
        Self { position: [0, 1] }
    }
}

impl<const NX: usize> Measurement<NX> for PositionFix {
    fn outputs(&self) -> usize {
        2
    }

    #[inline]
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        y[0] = x[self.position[0]];
        y[1] = x[self.position[1]];
    }

    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        for (o, &i) in self.position.iter().enumerate() {
            let mut g = SVector::<f64, NX>::zeros();
            g[i] = 1.0;
            sink(o, x[i], &g, &SMatrix::zeros());
        }
        true
    }

    fn output_names(&self) -> Vec<String> {
        ["pos_x", "pos_y"].map(String::from).to_vec()
    }

    fn informative(&self, y: &[f64], out: &mut [bool]) {
        for (o, v) in out.iter_mut().zip(y) {
            *o = v.is_finite();
        }
    }

    fn position_hint(&self, y: &[f64], informative: &[bool]) -> Option<[f64; 2]> {
        (informative[0] && informative[1]).then_some([y[0], y[1]])
    }
}
