//! ⌊x⌋ without a library call: on a baseline x86-64 target `f64::floor` is a call into libm (the
//! rounding instruction needs SSE4.1), which the per-point and per-atom loops of the grid
//! transfers feel.

/// ⌊x⌋, bit for bit the value of `f64::floor` for every x (−0.0, NaN and infinities included).
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    // beyond 2⁵² every double is an integer (and NaN, ±∞ pass through)
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x;
    }
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else if t < x {
        t
    } else {
        // an integer already: x itself keeps the sign of −0.0
        x
    }
}

/// ⌊x⌋ of both components.
#[inline(always)]
pub fn floor2(v: crate::Vec2) -> crate::Vec2 {
    crate::Vec2::new(floor(v.x), floor(v.y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn is_the_library_floor_bit_for_bit() {
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1e-300,
            1e-300,
            -7.25,
            2.999_999_999_999_999_6,
            -2.999_999_999_999_999_6,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_497.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            f64::MAX,
        ];
        // and a sweep across many magnitudes and both signs
        let mut x = 1e-8_f64;
        while x < 1e17 {
            values.extend([x, -x, x + 0.5, -x - 0.5]);
            x *= 1.37;
        }
        for v in values {
            assert_eq!(floor(v).to_bits(), v.floor().to_bits(), "{v:e}");
        }
        assert!(floor(f64::NAN).is_nan());
    }
}
