//! The unicycle with the derivatives `recede::model::codegen` generated from its right-hand
//! side (`unicycle_derivatives.rs`), shared by `tests/codegen.rs` and
//! `benches/derivatives.rs`.

use recede::model::{Dynamics, RhsDerivatives, Scalar, Unicycle};

include!("unicycle_derivatives.rs");

/// The unicycle's right-hand side with generated derivatives.
#[derive(Clone, Copy)]
pub struct GeneratedUnicycle;

impl Dynamics<3, 2> for GeneratedUnicycle {
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        Unicycle.rhs(x, u)
    }

    fn rhs_derivatives(
        &self,
        x: &[f64; 3],
        u: &[f64; 2],
        w: &[f64; 3],
    ) -> Option<RhsDerivatives<3, 2>> {
        Some(plain_unicycle_derivatives(x, u, w))
    }
}
