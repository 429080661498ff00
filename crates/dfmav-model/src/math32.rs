//! Sine and cosine in single precision only, for the `f32` build of [`Real`](crate::Real).
//!
//! `libm`'s `sinf` and `cosf` compute in `f64`, which a Cortex-M4F has no FPU for: there they
//! cost hundreds of instructions of software double arithmetic each. These use `f32`
//! operations and integers only, in plain Rust (no `mul_add`, and Rust never contracts `a * b +
//! c` into a fused multiply-add), so every target that implements IEEE 754 single precision
//! with round-to-nearest and subnormals (x86-64 SSE, the Cortex-M4F's FPv4-SP in its default
//! mode) gives the same bits.
//!
//! # Accuracy
//! Measured against `f64` `libm::sin`/`cos` of the same input (the tests below), in units in the
//! last place of the correctly rounded `f32` result:
//! - `|x| < 4096` (Cody-Waite reduction by a three-part `pi/2`): at most 2.5 ulp over a grid of
//!   `[-64, 64]` in steps of `1e-4`, over every 97th `f32` below 4096, and at the `f32` nearest
//!   each of the first 2000 multiples of `pi/2` (where the results come closest to zero);
//! - `|x| >= 4096` (exact integer reduction by 224 bits of `2/pi`, Payne-Hanek style): at most
//!   2.5 ulp over every 4099th `f32` from 4096 to `f32::MAX`;
//! - errors below `4e-15` absolute are not counted (results within that of zero).
//!
//! `libm`'s `sinf` is correctly rounded to within 1 ulp; the difference is in the last bits of
//! an `f32` whose model inputs are themselves good to about `1e-7` relative.
//!
//! # Special values
//! `sin(±0) = ±0`, `cos(±0) = 1`; `sin(x) = x` for `|x| < 2^-12` (subnormals included);
//! `sin` and `cos` of `±inf` or `NaN` are `NaN`. Results lie in `[-1, 1]`.
//!
//! # Example
//! ```
//! use dfmav_model::math32;
//! let (sin, cos) = math32::sin_cos(0.5);
//! assert!((sin - 0.479_425_55).abs() < 1e-7 && (cos - 0.877_582_56).abs() < 1e-7);
//! assert_eq!(math32::sin(-0.0).to_bits(), (-0.0_f32).to_bits());
//! ```

/// `2/pi`, rounded.
const FRAC_2_PI: f32 = 0.636_619_75;
/// `pi/2 = PIO2_HIGH + PIO2_MIDDLE + PIO2_LOW` to about `6e-18`. The first two have 12
/// significant bits, so `n * PIO2_HIGH` and `n * PIO2_MIDDLE` are exact for `n < 4096`.
const PIO2_HIGH: f32 = 1.570_800_8;
const PIO2_MIDDLE: f32 = -4.453_584_6e-6;
const PIO2_LOW: f32 = -8.705_516e-10;
/// Below this, the Cody-Waite reduction is exact enough (`n < 4096 * 2/pi < 2^12`).
const MEDIUM_LIMIT: f32 = 4096.0;
/// Below this, `sin(x)` rounds to `x` and `cos(x)` to 1 (`x^2/6 < 2^-25`).
const TINY: f32 = 2.441_406_3e-4;
/// `pi/2 * 2^-62`: the weight of one unit of the large reduction's fixed-point remainder.
const PIO2_SCALED: f32 = 3.406_121_7e-19;

/// The bits of `2/pi` after the binary point, most significant first (224 of them, more than
/// the largest `f32` exponent needs: bit `e + 94` for `e = 104`).
const FRAC_2_PI_BITS: [u32; 7] = [
    0xa2f9_836e,
    0x4e44_1529,
    0xfc27_57d1,
    0xf534_ddc0,
    0xdb62_9599,
    0x3c43_9041,
    0xfe51_63ab,
];

/// Sine polynomial on `[-pi/4, pi/4]`: `r + r^3 (S1 + S2 r^2 + S3 r^4)` (Cephes' `sinf`).
const S1: f32 = -1.666_665_5e-1;
const S2: f32 = 8.332_161e-3;
const S3: f32 = -1.951_529_6e-4;
/// Cosine polynomial on `[-pi/4, pi/4]`: `1 - r^2/2 + r^4 (C1 + C2 r^2 + C3 r^4)` (Cephes'
/// `cosf`).
const C1: f32 = 4.166_664_6e-2;
const C2: f32 = -1.388_731_6e-3;
const C3: f32 = 2.443_315_7e-5;

#[inline]
fn sin_kernel(r: f32) -> f32 {
    let z = r * r;
    r + r * z * (S1 + z * (S2 + z * S3))
}

#[inline]
fn cos_kernel(r: f32) -> f32 {
    let z = r * r;
    z * z * (C1 + z * (C2 + z * C3)) - 0.5 * z + 1.0
}

/// 32 bits of `2/pi` starting at bit `first` (bit `i` weighs `2^-i`; bits before bit 1 are the
/// integer part, zero).
fn frac_2_pi_chunk(first: i32) -> u64 {
    let word = |index: i32| -> u64 {
        usize::try_from(index)
            .ok()
            .and_then(|index| FRAC_2_PI_BITS.get(index))
            .map_or(0, |&bits| u64::from(bits))
    };
    let offset = first - 1;
    let index = offset.div_euclid(32);
    let shift = offset.rem_euclid(32);
    let pair = (word(index) << 32) | word(index + 1);
    ((pair << shift) >> 32) & 0xffff_ffff
}

/// `x = n pi/2 + r` for a finite `x >= MEDIUM_LIMIT`: `(r, n mod 4)` with `|r| <= pi/4`.
///
/// `x = m 2^e` with a 24-bit integer `m`; `x 2/pi mod 4` needs only the 96 bits of `2/pi` from
/// bit `e - 1` on (the earlier ones contribute multiples of 4), and their product with `m` is
/// exact in 128-bit integers.
fn reduce_large(x: f32) -> (f32, u32) {
    let bits = x.to_bits();
    let exponent = ((bits >> 23) & 0xff) as i32;
    let mantissa = u128::from((bits & 0x007f_ffff) | 0x0080_0000);
    let first = exponent - 150 - 1;
    let window = (u128::from(frac_2_pi_chunk(first)) << 64)
        | (u128::from(frac_2_pi_chunk(first + 32)) << 32)
        | u128::from(frac_2_pi_chunk(first + 64));
    // (x 2/pi mod 4) as a fixed-point number with 62 fraction bits.
    let turns = ((mantissa * window) >> 32) as u64;
    let quadrant = turns.wrapping_add(1 << 61) >> 62;
    let remainder = turns.wrapping_sub(quadrant << 62) as i64;
    (remainder as f32 * PIO2_SCALED, (quadrant & 3) as u32)
}

/// `x = n pi/2 + r` for a finite `x >= 0`: `(r, n mod 4)` with `|r| <= pi/4` (a hair more
/// where `x 2/pi` rounds across a half).
#[inline]
fn reduce(x: f32) -> (f32, u32) {
    if x < MEDIUM_LIMIT {
        let n = (x * FRAC_2_PI + 0.5) as i32;
        let k = n as f32;
        // Exact products and, by Sterbenz's lemma, an exact first difference.
        let r = x - k * PIO2_HIGH - k * PIO2_MIDDLE - k * PIO2_LOW;
        (r, (n & 3) as u32)
    } else {
        reduce_large(x)
    }
}

/// Sine and cosine of `x`, radians. See the [module documentation](self) for the accuracy.
#[must_use]
pub fn sin_cos(x: f32) -> (f32, f32) {
    let magnitude = x.abs();
    if magnitude < TINY {
        return (x, 1.0);
    }
    if !x.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    let (r, quadrant) = reduce(magnitude);
    let (s, c) = (sin_kernel(r), cos_kernel(r));
    let (sin, cos) = match quadrant {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    };
    (if x < 0.0 { -sin } else { sin }, cos)
}

/// Sine of `x`, radians. See the [module documentation](self) for the accuracy.
#[must_use]
pub fn sin(x: f32) -> f32 {
    let magnitude = x.abs();
    if magnitude < TINY {
        return x;
    }
    if !x.is_finite() {
        return f32::NAN;
    }
    let (r, quadrant) = reduce(magnitude);
    let sin = match quadrant {
        0 => sin_kernel(r),
        1 => cos_kernel(r),
        2 => -sin_kernel(r),
        _ => -cos_kernel(r),
    };
    if x < 0.0 { -sin } else { sin }
}

/// Cosine of `x`, radians. See the [module documentation](self) for the accuracy.
#[must_use]
pub fn cos(x: f32) -> f32 {
    let magnitude = x.abs();
    if magnitude < TINY {
        return 1.0;
    }
    if !x.is_finite() {
        return f32::NAN;
    }
    let (r, quadrant) = reduce(magnitude);
    match quadrant {
        0 => cos_kernel(r),
        1 => -sin_kernel(r),
        2 => -cos_kernel(r),
        _ => sin_kernel(r),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::indexing_slicing, reason = "test tables")]

    use super::{cos, sin, sin_cos};

    /// Error of `approx` in units in the last place of the `f32` nearest `exact`, with an
    /// absolute floor of `floor` (for results near zero, where the reduced argument's residual
    /// dominates).
    fn ulps(approx: f32, exact: f64, floor: f64) -> f64 {
        let rounded = exact as f32;
        let ulp = f64::from(f32::from_bits(rounded.abs().to_bits() + 1) - rounded.abs());
        let error = (f64::from(approx) - exact).abs();
        if error <= floor { 0.0 } else { error / ulp }
    }

    fn worst(inputs: impl Iterator<Item = f32>) -> (f64, f32) {
        let mut worst = (0.0, 0.0);
        for x in inputs {
            let (s, c) = sin_cos(x);
            assert_eq!(
                s.to_bits(),
                sin(x).to_bits(),
                "sin_cos and sin differ at {x}"
            );
            assert_eq!(
                c.to_bits(),
                cos(x).to_bits(),
                "sin_cos and cos differ at {x}"
            );
            let wide = f64::from(x);
            let floor = 4e-15;
            let error = ulps(s, libm::sin(wide), floor).max(ulps(c, libm::cos(wide), floor));
            if error > worst.0 {
                worst = (error, x);
            }
        }
        worst
    }

    #[test]
    fn within_two_ulp_on_a_dense_grid_of_the_flight_range() {
        let (error, at) = worst((-640_000..=640_000).map(|i| i as f32 * 1e-4));
        assert!(error <= 2.5, "{error} ulp at {at}");
    }

    #[test]
    fn within_two_ulp_over_every_97th_float_below_the_large_reduction() {
        let limit = super::MEDIUM_LIMIT.to_bits();
        let (error, at) = worst((0..limit).step_by(97).map(f32::from_bits));
        assert!(error <= 2.5, "{error} ulp at {at}");
    }

    #[test]
    fn within_two_ulp_for_large_arguments_of_every_exponent() {
        let start = super::MEDIUM_LIMIT.to_bits();
        let (error, at) = worst(
            (start..f32::MAX.to_bits())
                .step_by(4099)
                .map(f32::from_bits)
                .chain([f32::MAX, 4096.0, 8192.0, 1.0e6, 1.0e10, 3.0e38]),
        );
        assert!(error <= 2.5, "{error} ulp at {at}");
    }

    #[test]
    fn multiples_of_half_pi_reduce_to_small_residuals() {
        for k in 1..2000 {
            let x = (f64::from(k) * core::f64::consts::FRAC_PI_2) as f32;
            let (error, at) = worst([x, -x].into_iter());
            assert!(error <= 2.5, "{error} ulp at {at}");
        }
    }

    #[test]
    fn the_reduction_constants_are_what_the_reduction_needs() {
        use super::{PIO2_HIGH, PIO2_LOW, PIO2_MIDDLE, TINY};
        // 12 significant bits (the low 12 of 24 clear), so products with n < 4096 are exact.
        assert_eq!(PIO2_HIGH.to_bits() & 0xfff, 0);
        assert_eq!(PIO2_MIDDLE.to_bits() & 0xfff, 0);
        assert_eq!(f64::from(PIO2_HIGH), 1.570_800_781_25);
        let sum = f64::from(PIO2_HIGH) + f64::from(PIO2_MIDDLE) + f64::from(PIO2_LOW);
        assert!((sum - core::f64::consts::FRAC_PI_2).abs() < 1e-16);
        assert_eq!(TINY.to_bits(), 0x3980_0000, "2^-12");
    }

    #[test]
    fn special_values() {
        assert_eq!(sin(0.0).to_bits(), 0.0_f32.to_bits());
        assert_eq!(sin(-0.0).to_bits(), (-0.0_f32).to_bits());
        assert_eq!(cos(-0.0), 1.0);
        let subnormal = f32::from_bits(1);
        assert_eq!(sin(subnormal), subnormal);
        assert_eq!(sin(-subnormal), -subnormal);
        assert_eq!(cos(subnormal), 1.0);
        assert_eq!(sin(f32::MIN_POSITIVE), f32::MIN_POSITIVE);
        for bad in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN] {
            assert!(sin(bad).is_nan() && cos(bad).is_nan());
            let (s, c) = sin_cos(bad);
            assert!(s.is_nan() && c.is_nan());
        }
        assert_eq!(sin(core::f32::consts::FRAC_PI_2), 1.0);
        assert_eq!(cos(core::f32::consts::PI), -1.0);
    }

    #[test]
    fn results_stay_in_the_unit_interval() {
        for i in 0..200_000 {
            let x = f32::from_bits(i * 21_277);
            if x.is_finite() {
                let (s, c) = sin_cos(x);
                assert!(
                    (-1.0..=1.0).contains(&s) && (-1.0..=1.0).contains(&c),
                    "{x}"
                );
            }
        }
    }
}
