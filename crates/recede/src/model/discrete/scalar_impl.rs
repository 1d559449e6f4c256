//! The number-type boilerplate of the tapes: every operator and
//! function of [`num_dual::DualNum`] expressed through three primitives of the type,
//!
//! - `constant(v)`: a number without derivative;
//! - `un(op)`: the elementary function `op` ([`super::ops::Unary`]) of `self`;
//! - `bin(op, o)`: the elementary function `op` ([`super::ops::Binary`]) of `self` and `o`;
//!
//! - `sin_cos_pair()`: `(sin, cos)` of `self` (one evaluation of both where it can);
//!
//! and a field `v`, the value, and `peek()`, the value read to decide something (compared,
//! its sign taken): `v` for the tapes, which record afresh at every point, while the code
//! generator's recording notes that the evaluation may branch. The invoking module imports
//! `Unary` and `Binary`.

/// Implements the arithmetic, comparison and `DualNum` traits for `$($t)*` (generic
/// parameters `$g`) from its `constant`, `un` and `bin` primitives.
macro_rules! scalar_impls {
    ([$($g:tt)*] [$($t:tt)*]) => {

impl<$($g)*> Add for $($t)* {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        self.bin(Binary::Add, o)
    }
}
impl<$($g)*> Sub for $($t)* {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        self.bin(Binary::Sub, o)
    }
}
impl<$($g)*> Mul for $($t)* {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        self.bin(Binary::Mul, o)
    }
}
impl<$($g)*> Div for $($t)* {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        self.bin(Binary::Div, o)
    }
}
impl<$($g)*> Rem for $($t)* {
    type Output = Self;
    #[inline]
    fn rem(self, o: Self) -> Self {
        self.bin(Binary::Rem, o)
    }
}
impl<$($g)*> Neg for $($t)* {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.un(Unary::Neg)
    }
}

impl<$($g)*> Add<&$($t)*> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn add(self, o: &$($t)*) -> $($t)* { Add::add(self, *o) }
        }
        impl<$($g)*> Add<f64> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn add(self, o: f64) -> $($t)* { Add::add(self, <$($t)*>::constant(o)) }
        }
        impl<$($g)*> AddAssign for $($t)* {
            #[inline]
            fn add_assign(&mut self, o: $($t)*) { *self = Add::add(*self, o); }
        }
        impl<$($g)*> AddAssign<f64> for $($t)* {
            #[inline]
            fn add_assign(&mut self, o: f64) { *self = Add::add(*self, <$($t)*>::constant(o)); }
        }
    impl<$($g)*> Sub<&$($t)*> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn sub(self, o: &$($t)*) -> $($t)* { Sub::sub(self, *o) }
        }
        impl<$($g)*> Sub<f64> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn sub(self, o: f64) -> $($t)* { Sub::sub(self, <$($t)*>::constant(o)) }
        }
        impl<$($g)*> SubAssign for $($t)* {
            #[inline]
            fn sub_assign(&mut self, o: $($t)*) { *self = Sub::sub(*self, o); }
        }
        impl<$($g)*> SubAssign<f64> for $($t)* {
            #[inline]
            fn sub_assign(&mut self, o: f64) { *self = Sub::sub(*self, <$($t)*>::constant(o)); }
        }
    impl<$($g)*> Mul<&$($t)*> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn mul(self, o: &$($t)*) -> $($t)* { Mul::mul(self, *o) }
        }
        impl<$($g)*> Mul<f64> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn mul(self, o: f64) -> $($t)* { Mul::mul(self, <$($t)*>::constant(o)) }
        }
        impl<$($g)*> MulAssign for $($t)* {
            #[inline]
            fn mul_assign(&mut self, o: $($t)*) { *self = Mul::mul(*self, o); }
        }
        impl<$($g)*> MulAssign<f64> for $($t)* {
            #[inline]
            fn mul_assign(&mut self, o: f64) { *self = Mul::mul(*self, <$($t)*>::constant(o)); }
        }
    impl<$($g)*> Div<&$($t)*> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn div(self, o: &$($t)*) -> $($t)* { Div::div(self, *o) }
        }
        impl<$($g)*> Div<f64> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn div(self, o: f64) -> $($t)* { Div::div(self, <$($t)*>::constant(o)) }
        }
        impl<$($g)*> DivAssign for $($t)* {
            #[inline]
            fn div_assign(&mut self, o: $($t)*) { *self = Div::div(*self, o); }
        }
        impl<$($g)*> DivAssign<f64> for $($t)* {
            #[inline]
            fn div_assign(&mut self, o: f64) { *self = Div::div(*self, <$($t)*>::constant(o)); }
        }
    impl<$($g)*> Rem<&$($t)*> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn rem(self, o: &$($t)*) -> $($t)* { Rem::rem(self, *o) }
        }
        impl<$($g)*> Rem<f64> for $($t)* {
            type Output = $($t)*;
            #[inline]
            fn rem(self, o: f64) -> $($t)* { Rem::rem(self, <$($t)*>::constant(o)) }
        }
        impl<$($g)*> RemAssign for $($t)* {
            #[inline]
            fn rem_assign(&mut self, o: $($t)*) { *self = Rem::rem(*self, o); }
        }
        impl<$($g)*> RemAssign<f64> for $($t)* {
            #[inline]
            fn rem_assign(&mut self, o: f64) { *self = Rem::rem(*self, <$($t)*>::constant(o)); }
        }


impl<$($g)*> PartialEq for $($t)* {
    fn eq(&self, o: &Self) -> bool {
        self.peek() == o.peek()
    }
}
impl<$($g)*> PartialOrd for $($t)* {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        self.peek().partial_cmp(&o.peek())
    }
}
impl<$($g)*> PartialEq<f64> for $($t)* {
    fn eq(&self, o: &f64) -> bool {
        self.peek() == *o
    }
}
impl<$($g)*> PartialOrd<f64> for $($t)* {
    fn partial_cmp(&self, o: &f64) -> Option<std::cmp::Ordering> {
        self.peek().partial_cmp(o)
    }
}
impl<$($g)*> fmt::Display for $($t)* {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{}", self.v)
    }
}
impl<$($g)*> Zero for $($t)* {
    fn zero() -> Self {
        Self::constant(0.0)
    }
    fn is_zero(&self) -> bool {
        self.peek() == 0.0
    }
}
impl<$($g)*> One for $($t)* {
    fn one() -> Self {
        Self::constant(1.0)
    }
}
impl<$($g)*> Num for $($t)* {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, radix: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, radix).map(Self::constant)
    }
}
impl<$($g)*> Signed for $($t)* {
    fn abs(&self) -> Self {
        self.un(Unary::Abs)
    }
    fn abs_sub(&self, o: &Self) -> Self {
        if self.peek() <= o.peek() {
            Self::constant(0.0)
        } else {
            *self - *o
        }
    }
    fn signum(&self) -> Self {
        Self::constant(self.peek().signum())
    }
    fn is_positive(&self) -> bool {
        self.peek().is_sign_positive()
    }
    fn is_negative(&self) -> bool {
        self.peek().is_sign_negative()
    }
}
impl<$($g)*> Inv for $($t)* {
    type Output = Self;
    fn inv(self) -> Self {
        self.recip()
    }
}
impl<$($g)*> Sum for $($t)* {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::constant(0.0), |a, b| a + b)
    }
}
impl<$($g)*> Product for $($t)* {
    fn product<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::constant(1.0), |a, b| a * b)
    }
}
impl<$($g)*> FromPrimitive for $($t)* {
    fn from_i64(n: i64) -> Option<Self> {
        Some(Self::constant(n as f64))
    }
    fn from_u64(n: u64) -> Option<Self> {
        Some(Self::constant(n as f64))
    }
    fn from_f64(n: f64) -> Option<Self> {
        Some(Self::constant(n))
    }
}
impl<$($g)*> From<f64> for $($t)* {
    fn from(v: f64) -> Self {
        Self::constant(v)
    }
}
impl<$($g)*> DualStruct for $($t)* {
    type Real = f64;
    type Inner = f64;
    fn re(&self) -> f64 {
        self.peek()
    }
    fn from_inner(inner: &f64) -> Self {
        Self::constant(*inner)
    }
}
impl<$($g)*> Mappable<Self> for $($t)* {
    type Output<O> = O;
    fn map_dual<G: Fn(Self) -> O, O>(self, g: G) -> O {
        g(self)
    }
}

impl<$($g)*> DualNum for $($t)* {
    type Primitive = f64;
    const NDERIV: usize = 2;
    type InnerDual = f64;

    fn from_re(re: f64) -> Self {
        Self::constant(re)
    }
    fn scale(self, factor: &f64) -> Self {
        self * *factor
    }
    fn recip(&self) -> Self {
        self.un(Unary::Recip)
    }
    fn powi(&self, n: i32) -> Self {
        match n {
            0 => Self::constant(1.0),
            1 => *self,
            _ => self.un(Unary::Powi(n)),
        }
    }
    fn powf(&self, n: f64) -> Self {
        if n == 0.0 {
            return Self::constant(1.0);
        }
        self.un(Unary::Powf(n))
    }
    fn log(&self, base: f64) -> Self {
        self.un(Unary::Log(base))
    }
    fn log2(&self) -> Self {
        self.un(Unary::Log2)
    }
    fn log10(&self) -> Self {
        self.un(Unary::Log10)
    }
    fn sin_cos(&self) -> (Self, Self) {
        self.sin_cos_pair()
    }
    fn atan2(&self, o: Self) -> Self {
        self.bin(Binary::Atan2, o)
    }
    fn sqrt(&self) -> Self {
        self.un(Unary::Sqrt)
    }
    fn cbrt(&self) -> Self {
        self.un(Unary::Cbrt)
    }
    fn exp(&self) -> Self {
        self.un(Unary::Exp)
    }
    fn exp2(&self) -> Self {
        self.un(Unary::Exp2)
    }
    fn exp_m1(&self) -> Self {
        self.un(Unary::ExpM1)
    }
    fn ln(&self) -> Self {
        self.un(Unary::Ln)
    }
    fn ln_1p(&self) -> Self {
        self.un(Unary::Ln1p)
    }
    fn sin(&self) -> Self {
        self.un(Unary::Sin)
    }
    fn cos(&self) -> Self {
        self.un(Unary::Cos)
    }
    fn tan(&self) -> Self {
        self.un(Unary::Tan)
    }
    fn asin(&self) -> Self {
        self.un(Unary::Asin)
    }
    fn acos(&self) -> Self {
        self.un(Unary::Acos)
    }
    fn atan(&self) -> Self {
        self.un(Unary::Atan)
    }
    fn sinh(&self) -> Self {
        self.un(Unary::Sinh)
    }
    fn cosh(&self) -> Self {
        self.un(Unary::Cosh)
    }
    fn tanh(&self) -> Self {
        self.un(Unary::Tanh)
    }
    fn asinh(&self) -> Self {
        self.un(Unary::Asinh)
    }
    fn acosh(&self) -> Self {
        self.un(Unary::Acosh)
    }
    fn atanh(&self) -> Self {
        self.un(Unary::Atanh)
    }
    fn sph_j0(&self) -> Self {
        self.sin() / *self
    }
    fn sph_j1(&self) -> Self {
        let (s, c) = self.sin_cos();
        (s - *self * c) / (*self * *self)
    }
    fn sph_j2(&self) -> Self {
        let (s, c) = self.sin_cos();
        let x2 = *self * *self;
        ((-x2 + 3.0) * s - *self * c * 3.0) / (x2 * *self)
    }
}

    };
}
pub(crate) use scalar_impls;

/// Runs `$body` with the const `$n` bound to the runtime width `$w` (1 to 32).
macro_rules! with_width {
    ($w:expr, $n:ident => $body:expr) => {
        $crate::model::discrete::scalar_impl::with_width!(@arms $w, $n, $body, 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16
            17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32)
    };
    (@arms $w:expr, $n:ident, $body:expr, $($k:literal)*) => {
        match $w {
            $($k => {
                const $n: usize = $k;
                $body
            })*
            _ => unreachable!("widths above 32 are refused before"),
        }
    };
}
pub(super) use with_width;
