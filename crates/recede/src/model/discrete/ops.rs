//! The elementary operations of a right-hand side with their values and first and second
//! local partial derivatives: one definition shared by the recording number types. The
//! values are those of the plain `f64` functions, so that a recorded step's value equals
//! the plain evaluation's bit for bit.

/// A function of one argument.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unary {
    /// `-x`.
    Neg,
    /// `|x|` (slope 1 at 0).
    Abs,
    /// `1 / x`.
    Recip,
    /// `x^n` for `n` other than 0 and 1.
    Powi(i32),
    /// `x^p` for `p` other than 0.
    Powf(f64),
    /// The square root.
    Sqrt,
    /// The cube root.
    Cbrt,
    /// `e^x`.
    Exp,
    /// `2^x`.
    Exp2,
    /// `e^x - 1`.
    ExpM1,
    /// The natural logarithm.
    Ln,
    /// The logarithm in a base.
    Log(f64),
    /// The base-2 logarithm (its own function: `f64::log2` is not `log(x, 2)` to the bit).
    Log2,
    /// The base-10 logarithm (`f64::log10`).
    Log10,
    /// `ln(1 + x)`.
    Ln1p,
    /// The sine.
    Sin,
    /// The cosine.
    Cos,
    /// The tangent.
    Tan,
    /// The arcsine.
    Asin,
    /// The arccosine.
    Acos,
    /// The arctangent.
    Atan,
    /// The hyperbolic sine.
    Sinh,
    /// The hyperbolic cosine.
    Cosh,
    /// The hyperbolic tangent.
    Tanh,
    /// The inverse hyperbolic sine.
    Asinh,
    /// The inverse hyperbolic cosine.
    Acosh,
    /// The inverse hyperbolic tangent.
    Atanh,
}

/// A function of two arguments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binary {
    /// `x + y`.
    Add,
    /// `x - y`.
    Sub,
    /// `x * y`.
    Mul,
    /// `x / y`.
    Div,
    /// The remainder `x % y`.
    Rem,
    /// `atan2(y, x)` with `y` first.
    Atan2,
}

/// `(phi(x), phi'(x), phi''(x))`.
// Always inlined: generated code calls it with a constant operation, which then folds
// to that operation's few lines (a call per operation cost more than the arithmetic).
#[inline(always)]
pub fn unary(op: Unary, x: f64) -> (f64, f64, f64) {
    match op {
        Unary::Neg => (-x, -1.0, 0.0),
        Unary::Abs => (x.abs(), if x < 0.0 { -1.0 } else { 1.0 }, 0.0),
        Unary::Recip => {
            let r = 1.0 / x;
            (r, -r * r, 2.0 * r * r * r)
        }
        Unary::Powi(n) => {
            let p2 = x.powi(n - 2);
            let p1 = p2 * x;
            let nf = f64::from(n);
            (x.powi(n), nf * p1, nf * (nf - 1.0) * p2)
        }
        Unary::Powf(n) => {
            let p2 = x.powf(n - 2.0);
            let p1 = p2 * x;
            (x.powf(n), n * p1, n * (n - 1.0) * p2)
        }
        Unary::Sqrt => {
            let s = x.sqrt();
            let d1 = 0.5 / s;
            (s, d1, -0.5 * d1 / x)
        }
        Unary::Cbrt => {
            let c = x.cbrt();
            let d1 = c / (3.0 * x);
            (c, d1, -2.0 * d1 / (3.0 * x))
        }
        Unary::Exp => {
            let e = x.exp();
            (e, e, e)
        }
        Unary::Exp2 => {
            let e = x.exp2();
            let l = std::f64::consts::LN_2;
            (e, e * l, e * l * l)
        }
        Unary::ExpM1 => {
            let e = x.exp();
            (x.exp_m1(), e, e)
        }
        Unary::Ln => {
            let r = 1.0 / x;
            (x.ln(), r, -r * r)
        }
        Unary::Log2 => {
            let r = 1.0 / (x * std::f64::consts::LN_2);
            (x.log2(), r, -r / x)
        }
        Unary::Log10 => {
            let r = 1.0 / (x * std::f64::consts::LN_10);
            (x.log10(), r, -r / x)
        }
        Unary::Log(base) => {
            let r = 1.0 / (x * base.ln());
            (x.log(base), r, -r / x)
        }
        Unary::Ln1p => {
            let r = 1.0 / (1.0 + x);
            (x.ln_1p(), r, -r * r)
        }
        Unary::Sin => {
            let (s, c) = x.sin_cos();
            (s, c, -s)
        }
        Unary::Cos => {
            let (s, c) = x.sin_cos();
            (c, -s, -c)
        }
        Unary::Tan => {
            let t = x.tan();
            let d1 = 1.0 + t * t;
            (t, d1, 2.0 * t * d1)
        }
        Unary::Asin => {
            let r = 1.0 / (1.0 - x * x);
            let d1 = r.sqrt();
            (x.asin(), d1, x * d1 * r)
        }
        Unary::Acos => {
            let r = 1.0 / (1.0 - x * x);
            let d1 = r.sqrt();
            (x.acos(), -d1, -x * d1 * r)
        }
        Unary::Atan => {
            let r = 1.0 / (1.0 + x * x);
            (x.atan(), r, -2.0 * x * r * r)
        }
        Unary::Sinh => {
            let (s, c) = (x.sinh(), x.cosh());
            (s, c, s)
        }
        Unary::Cosh => {
            let (s, c) = (x.sinh(), x.cosh());
            (c, s, c)
        }
        Unary::Tanh => {
            let t = x.tanh();
            let d1 = 1.0 - t * t;
            (t, d1, -2.0 * t * d1)
        }
        Unary::Asinh => {
            let r = 1.0 / (x * x + 1.0);
            let d1 = r.sqrt();
            (x.asinh(), d1, -x * d1 * r)
        }
        Unary::Acosh => {
            let r = 1.0 / (x * x - 1.0);
            let d1 = r.sqrt();
            (x.acosh(), d1, -x * d1 * r)
        }
        Unary::Atanh => {
            let r = 1.0 / (1.0 - x * x);
            (x.atanh(), r, 2.0 * x * r * r)
        }
    }
}

/// `(phi(x, y), [phi_x, phi_y, phi_xx, phi_xy, phi_yy])`.
#[inline(always)]
pub fn binary(op: Binary, x: f64, y: f64) -> (f64, [f64; 5]) {
    match op {
        Binary::Add => (x + y, [1.0, 1.0, 0.0, 0.0, 0.0]),
        Binary::Sub => (x - y, [1.0, -1.0, 0.0, 0.0, 0.0]),
        Binary::Mul => (x * y, [y, x, 0.0, 1.0, 0.0]),
        Binary::Div => {
            let inv = 1.0 / y;
            let q = x / y;
            (q, [inv, -q * inv, 0.0, -inv * inv, 2.0 * q * inv * inv])
        }
        Binary::Rem => (x % y, [1.0, -(x / y).trunc(), 0.0, 0.0, 0.0]),
        Binary::Atan2 => {
            // d/dy = x / r2, d/dx = -y / r2 (here y is the first argument).
            let (y, x) = (x, y);
            let r2 = x * x + y * y;
            let r4 = r2 * r2;
            (
                y.atan2(x),
                [
                    x / r2,
                    -y / r2,
                    -2.0 * x * y / r4,
                    (y * y - x * x) / r4,
                    2.0 * x * y / r4,
                ],
            )
        }
    }
}
