use super::Scalar;
use std::f64::consts::PI;

/// Above this size the shift `round(a / 2pi) * 2pi` loses the angle to cancellation; below it
/// the shift is kept, so that wrapped values of ordinary angles stay bit for bit as before.
const LARGE_ANGLE: f64 = 1e6;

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
    if a.abs() > LARGE_ANGLE {
        // `round(a / 2pi) * 2pi` is as large as `a`, so `a - shift` cancels catastrophically
        // (at 1e300 it leaves about 1e284). `rem_euclid` is exact at any size. Only the real
        // part moves; `angle - a` keeps the derivative parts and has a zero real part.
        let mut r = a.rem_euclid(2.0 * PI);
        if r > PI {
            r -= 2.0 * PI;
        }
        return angle - S::from(a) + S::from(r);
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
    fn huge_angles_land_in_range_with_their_derivative() {
        use num_dual::Dual64;
        for a in [1e7, -1e7, 1e12, 1e300, -1e300, f64::MAX, f64::MIN] {
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a:e} -> {w}");
            if a.abs() < 1e13 {
                // Still resolvable in f64: a whole number of turns was taken off.
                let turns = (a - w) / (2.0 * PI);
                assert!((turns - turns.round()).abs() < 1e-3, "{a:e}: {turns}");
            }
            let d = wrap_angle(Dual64::new(a, 1.0));
            assert_eq!((d.re, d.eps), (w, 1.0), "{a:e}");
        }
        // The old formula left about 1e284 here.
        assert!(wrap_angle(1e300_f64).abs() <= PI);
        assert!(wrap_angle(f64::NAN).is_nan());
        // No branch to land on: NaN, as before, for the caller to reject.
        assert!(wrap_angle(f64::INFINITY).is_nan());
    }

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
