use super::Scalar;
use std::f64::consts::PI;

/// Wraps an angle (or angle difference) to (-pi, pi].
///
/// For dual numbers only the real part is shifted, by a multiple of 2 pi, so the derivative
/// of the wrapped value is the derivative of the input (1 away from the jump).
#[inline]
pub fn wrap_angle<S: Scalar>(angle: S) -> S {
    let a = angle.re();
    if a > -PI && a <= PI {
        return angle;
    }
    let mut shift = (a / (2.0 * PI)).round() * 2.0 * PI;
    // Land in (-pi, pi]: an input of exactly -pi goes to +pi.
    if a - shift <= -PI {
        shift -= 2.0 * PI;
    } else if a - shift > PI {
        shift += 2.0 * PI;
    }
    angle - shift
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_into_half_open_interval() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(2.0 * PI + 0.25) - 0.25).abs() < 1e-12);
        assert!((wrap_angle(-2.0 * PI - 0.25) + 0.25).abs() < 1e-12);
        for i in -1000..1000 {
            let a = i as f64 * 0.037;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
