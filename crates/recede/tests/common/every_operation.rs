//! A right-hand side that uses every elementary operation the recording numbers know, with
//! nodes and constants on either side of the binary ones: the code generator's test model
//! (`tests/codegen.rs`), whose generated derivatives sit in `every_operation_derivatives.rs`.
//! Its arguments stay inside the functions' domains at the points the test draws
//! (states and controls in [-1, 1]).
//!
//! Dual numbers have no remainder, so the reference twin (`EveryOperation<true>`) writes
//! `x % y` as `x - y trunc(x / y)` with the quotient's integer part a constant, which has
//! the same derivatives where the remainder is smooth.

use recede::model::{lift, Dynamics, Scalar};

/// Three states, two controls, every operation (`REFERENCE`: the remainder rewritten).
#[derive(Debug, Clone, Copy, Default)]
pub struct EveryOperation<const REFERENCE: bool>;

/// `x % y`, or in the reference twin the same value through operations dual numbers have.
fn rem<S: Scalar, const REFERENCE: bool>(x: S, y: S) -> S {
    if REFERENCE {
        x - y * lift::<S>((x.re() / y.re()).trunc())
    } else {
        x % y
    }
}

impl<const REFERENCE: bool> Dynamics<3, 2> for EveryOperation<REFERENCE> {
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        let (a, b, c) = (x[0], x[1], x[2]);
        let (p, q) = (u[0], u[1]);
        let unit = (a * b + q).tanh() * 0.9; // in (-0.9, 0.9)
        let positive = (b * c).exp() + p * p; // > 0
        let above_one = c * c + 1.5;
        let f0 = -a
            + (a - q * 0.5).abs()
            + (b + 2.0).recip()
            + a.powi(3)
            + (b + 2.5).powi(-2)
            + positive.powf(1.7)
            + positive.sqrt()
            + (a * c + 2.0).cbrt()
            + (c * 0.5).exp()
            + b.exp2()
            + (a * q).exp_m1()
            + positive.ln()
            + positive.log10()
            + positive.log2()
            + positive.log(3.0)
            + positive.ln_1p();
        let f1 = (a * p).sin() * c.cos() + (b * 0.3).tan() + unit.asin() - unit.acos()
            + (a * b).atan()
            + c.sinh() * p.cosh()
            + (b - p).tanh()
            + (a * q).asinh()
            + above_one.acosh()
            + unit.atanh();
        let (s, k) = (a * b).sin_cos();
        let f2 = a * b + a * 2.0 + b * 3.0 - (c - 1.0) - (lift::<S>(2.0) - p)
            + a / (b + 3.0)
            + a / 4.0
            + lift::<S>(5.0) / (b + 3.0)
            + rem::<S, REFERENCE>(a * 7.0 + 10.0, b + 2.5)
            + rem::<S, REFERENCE>(c + 1.5, lift(0.7))
            + rem::<S, REFERENCE>(lift(9.0), p + 3.0)
            + a.atan2(b + 2.0)
            + c.atan2(lift(2.0))
            + lift::<S>(0.5).atan2(q + 2.0)
            + a * a
            + s * k
            + lift::<S>(3.0) * q;
        [f0, f1, f2]
    }
}
