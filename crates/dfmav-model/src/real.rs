//! The float abstraction every model and control function is generic over.

use core::fmt::{Debug, Display};
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real scalar: `f64` for the simulator, `f32` for single-precision flight FPUs.
///
/// Transcendental functions are plain Rust, whether or not `std` is linked anywhere in the
/// build, so the same inputs give the same bits in firmware, in the simulator, in tests and in
/// the Python bindings: [`libm`] for both types, except `f32`'s sine and cosine, which are
/// [`math32`](crate::math32)'s (`libm`'s compute in `f64`, which a Cortex-M4F does in software).
/// Neither uses `mul_add`, and Rust does not contract multiplications and additions into fused
/// ones, so no target's FMA changes a result.
///
/// The trait is open so that a test can instantiate the model with, say, dual numbers for
/// exact derivatives; the project itself only uses `f32` and `f64`.
///
/// # Example
/// ```
/// use dfmav_model::Real;
/// fn hypotenuse<T: Real>(a: T, b: T) -> T {
///     (a * a + b * b).sqrt()
/// }
/// assert_eq!(hypotenuse(3.0_f64, 4.0), 5.0);
/// assert_eq!(hypotenuse(3.0_f32, 4.0), 5.0);
/// ```
pub trait Real:
    Copy
    + PartialOrd
    + Debug
    + Display
    + Default
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// `0`.
    const ZERO: Self;
    /// `1`.
    const ONE: Self;
    /// `2`.
    const TWO: Self;
    /// `1/2`.
    const HALF: Self;
    /// `pi`.
    const PI: Self;
    /// Machine epsilon of the type.
    const EPSILON: Self;
    /// The largest finite value of the type.
    const MAX: Self;

    /// Converts an `f64` constant (rounding to nearest for `f32`).
    fn lit(value: f64) -> Self;
    /// Converts to `f64` (exact for both `f32` and `f64`).
    fn to_f64(self) -> f64;
    /// Converts a count of nanoseconds to seconds.
    ///
    /// `f64`: whole seconds plus the rest, exact to the last bit over a run's spans. `f32`: the
    /// count rounded to `f32` (two integer-to-float conversions past `i32`, no 64-bit
    /// division), then divided by `1e9` (exact in `f32`): within 1.5 ulp of `nanos * 1e-9`.
    fn from_nanos(nanos: i64) -> Self;

    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Sine and cosine together.
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    /// Tangent.
    fn tan(self) -> Self;
    /// Four-quadrant arctangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
    /// Square root (`NaN` for negative input).
    fn sqrt(self) -> Self;
    /// Exponential.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// `true` unless the value is `NaN` or infinite.
    fn is_finite(self) -> bool;

    /// The smaller of two values; returns `other` if `self` is `NaN`.
    #[inline]
    fn min(self, other: Self) -> Self {
        if self < other { self } else { other }
    }
    /// The larger of two values; returns `other` if `self` is `NaN`.
    #[inline]
    fn max(self, other: Self) -> Self {
        if self > other { self } else { other }
    }
    /// Clamps into `[low, high]`; a `NaN` input maps to `low`.
    ///
    /// Requires `low <= high`; unlike `f64::clamp` it never panics.
    #[inline]
    fn clamp_to(self, low: Self, high: Self) -> Self {
        if self > high {
            high
        } else if self >= low {
            self
        } else {
            low
        }
    }
    /// `+1` for positive values, `-1` for negative values and `0` for zero and `NaN`.
    #[inline]
    fn sign(self) -> Self {
        if self > Self::ZERO {
            Self::ONE
        } else if self < Self::ZERO {
            -Self::ONE
        } else {
            Self::ZERO
        }
    }
    /// `self * self`.
    #[inline]
    fn squared(self) -> Self {
        self * self
    }
}

macro_rules! impl_real {
    ($t:ty, $from_nanos:path, $sin:path, $cos:path, $tan:path, $atan2:path, $sqrt:path, $exp:path, $ln:path, $abs:path, $sincos:path) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const TWO: Self = 2.0;
            const HALF: Self = 0.5;
            const PI: Self = core::f64::consts::PI as $t;
            const EPSILON: Self = <$t>::EPSILON;
            const MAX: Self = <$t>::MAX;

            #[inline]
            fn lit(value: f64) -> Self {
                value as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                f64::from(self)
            }
            #[inline]
            fn from_nanos(nanos: i64) -> Self {
                $from_nanos(nanos)
            }
            #[inline]
            fn sin(self) -> Self {
                $sin(self)
            }
            #[inline]
            fn cos(self) -> Self {
                $cos(self)
            }
            #[inline]
            fn sin_cos(self) -> (Self, Self) {
                $sincos(self)
            }
            #[inline]
            fn tan(self) -> Self {
                $tan(self)
            }
            #[inline]
            fn atan2(self, x: Self) -> Self {
                $atan2(self, x)
            }
            #[inline]
            fn sqrt(self) -> Self {
                $sqrt(self)
            }
            #[inline]
            fn exp(self) -> Self {
                $exp(self)
            }
            #[inline]
            fn ln(self) -> Self {
                $ln(self)
            }
            #[inline]
            fn abs(self) -> Self {
                $abs(self)
            }
            #[inline]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}

/// Whole seconds plus the rest, so that the conversion is exact to the last bit.
#[inline]
fn f64_from_nanos(nanos: i64) -> f64 {
    let seconds = nanos.div_euclid(1_000_000_000);
    let rest = nanos.rem_euclid(1_000_000_000);
    (seconds as f64) + (rest as f64) * 1.0e-9
}

/// The count as `f32`, divided by `1e9`. Within `i32` (2.1 s, every span of a tick but the
/// phase clocks of long phases) that is one conversion instruction and one division on an
/// FPU; beyond, the high and low 32 bits convert separately. No 64-bit division either way,
/// which a 32-bit core does in software.
#[inline]
fn f32_from_nanos(nanos: i64) -> f32 {
    let count = match i32::try_from(nanos) {
        Ok(short) => short as f32,
        Err(_) => ((nanos >> 32) as i32) as f32 * 4_294_967_296.0 + (nanos as u32) as f32,
    };
    count / 1.0e9
}

impl_real!(
    f64,
    f64_from_nanos,
    libm::sin,
    libm::cos,
    libm::tan,
    libm::atan2,
    libm::sqrt,
    libm::exp,
    libm::log,
    libm::fabs,
    libm::sincos
);
impl_real!(
    f32,
    f32_from_nanos,
    crate::math32::sin,
    crate::math32::cos,
    libm::tanf,
    libm::atan2f,
    libm::sqrtf,
    libm::expf,
    libm::logf,
    libm::fabsf,
    crate::math32::sin_cos
);

#[cfg(test)]
mod tests {
    use super::Real;

    #[test]
    fn clamp_maps_nan_to_the_lower_bound() {
        assert_eq!(f64::NAN.clamp_to(1.0, 2.0), 1.0);
        assert_eq!(3.0_f64.clamp_to(1.0, 2.0), 2.0);
        assert_eq!(1.5_f32.clamp_to(1.0, 2.0), 1.5);
    }

    #[test]
    fn nanos_convert_exactly_for_whole_seconds() {
        assert_eq!(f64::from_nanos(45_000_000_000), 45.0);
        assert_eq!(f32::from_nanos(1_500_000_000), 1.5);
        assert_eq!(f64::from_nanos(-500_000_000), -0.5);
        assert_eq!(f32::from_nanos(-500_000_000), -0.5);
        assert_eq!(f32::from_nanos(45_000_000_000), 45.0);
    }

    #[test]
    fn f32_nanos_are_within_one_and_a_half_ulp() {
        let spans = (0..200_000_i64).map(|i| i * 7_919_993).chain([
            i64::from(i32::MAX),
            i64::from(i32::MAX) + 1,
            -(1 << 40),
            1 << 62,
        ]);
        for nanos in spans.flat_map(|n| [n, -n]) {
            let exact = nanos as f64 * 1e-9;
            let single = f32::from_nanos(nanos);
            let ulp = f64::from(f32::from_bits((exact as f32).abs().to_bits() + 1))
                - f64::from((exact as f32).abs());
            assert!(
                (f64::from(single) - exact).abs() <= 1.5 * ulp,
                "{nanos} ns: {single} s"
            );
        }
    }
}
