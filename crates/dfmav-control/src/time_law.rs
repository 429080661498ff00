//! Time laws: `rho(t)` as a double integrator of a piecewise-constant `rho''` (SPEC 6, 9).
//!
//! A law starts at a known instant from `(rho, rho')` and follows one [`Primitive`]. Every sample
//! is evaluated in closed form from the start values (no accumulated integration error, no loop),
//! so a sample costs the same at any time and is exact in the law's own terms.

use dfmav_model::{Real, TimeLawSample};

/// How `rho''` evolves after the law starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive<T> {
    /// `rho'' = 0`: keep the start rate (a hold when the start rate is zero).
    Coast,
    /// `rho'' = accel`, optionally until `rho'` reaches `until_rate`, then coast at that rate.
    ///
    /// If `rho'` is already at or past `until_rate` in the direction of `accel`, the law coasts
    /// from the start (SPEC 9).
    Accelerate {
        /// `rho''`, per second squared.
        accel: T,
        /// The rate at which the acceleration stops, per second.
        until_rate: Option<T>,
    },
    /// Exponential growth, `rho'' = gain rho'`, until `|rho'|` reaches `|until_rate|`, then a
    /// coast at that rate: `rho' = rho'_0 exp(gain t)`, so the rate grows linearly with the
    /// distance travelled, `rho' = rho'_0 + gain (rho - rho_0)`, and `rho'' / rho' = gain`
    /// throughout. This is the shape of the designed docking approach ([`crate::approach`]):
    /// the ratio `F_X / alpha_V_dot` at the impact does not depend on where the wall is.
    ///
    /// If `rho'_0` is zero, of the other sign than `until_rate`, or already at or past it, the
    /// law coasts from the start (as [`Primitive::Accelerate`] does).
    Exponential {
        /// `rho'' / rho'`, 1/s, > 0.
        gain: T,
        /// The rate at which the growth stops, per second, non-zero.
        until_rate: T,
    },
    /// A trapezoidal rate profile: from the start rate to `peak_rate` at `|accel|`, coast, then
    /// back to zero rate at `|accel|`, ending `duration` seconds after the start; then a hold.
    ///
    /// If the ramps do not fit in `duration` the coast is dropped and the ramps run their course.
    Trapezoid {
        /// The coasting rate, per second (its sign gives the direction).
        peak_rate: T,
        /// The ramp acceleration magnitude, per second squared, > 0.
        accel: T,
        /// Total duration of the profile, s, > 0.
        duration: T,
    },
}

impl<T: Real> Primitive<T> {
    /// `true` when every number is finite and the profile is feasible
    /// (positive acceleration and duration for a trapezoid).
    #[must_use]
    pub fn is_valid(&self) -> bool {
        match *self {
            Self::Coast => true,
            Self::Accelerate { accel, until_rate } => {
                accel.is_finite() && until_rate.is_none_or(Real::is_finite)
            }
            Self::Exponential { gain, until_rate } => {
                gain.is_finite() && until_rate.is_finite() && gain > T::ZERO
            }
            Self::Trapezoid {
                peak_rate,
                accel,
                duration,
            } => {
                peak_rate.is_finite()
                    && accel.is_finite()
                    && duration.is_finite()
                    && accel > T::ZERO
                    && duration > T::ZERO
            }
        }
    }
}

/// One constant-acceleration segment: starts `start` seconds after the law's origin.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment<T> {
    start: T,
    value: T,
    rate: T,
    accel: T,
}

impl<T: Real> Segment<T> {
    #[inline]
    fn end_state(&self, end: T) -> (T, T) {
        let dt = end - self.start;
        (
            self.value + self.rate * dt + T::HALF * self.accel * dt * dt,
            self.rate + self.accel * dt,
        )
    }
}

/// A running time law: at most four constant-acceleration segments, the last unbounded. The
/// first segment may instead grow exponentially ([`Primitive::Exponential`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeLaw<T> {
    origin_nanos: i64,
    segments: [Segment<T>; 4],
    /// `rho'' / rho'` of an exponential first segment, 1/s; zero for a constant acceleration.
    growth: T,
}

impl<T: Real> TimeLaw<T> {
    /// A law at rest at `value` from `origin_nanos`.
    #[must_use]
    pub fn at_rest(origin_nanos: i64, value: T) -> Self {
        Self::start(origin_nanos, value, T::ZERO, Primitive::Coast)
    }

    /// Starts `primitive` at `origin_nanos` (time in nanoseconds on the controller's clock) from
    /// `rho = value`, `rho' = rate`.
    #[must_use]
    pub fn start(origin_nanos: i64, value: T, rate: T, primitive: Primitive<T>) -> Self {
        let first = Segment {
            start: T::ZERO,
            value,
            rate,
            accel: T::ZERO,
        };
        let mut segments = [first; 4];
        let mut growth = T::ZERO;
        match primitive {
            Primitive::Coast => {}
            Primitive::Accelerate { accel, until_rate } => {
                let stop = until_rate.map(|target| {
                    let gap = target - rate;
                    if gap * accel > T::ZERO {
                        (gap / accel, target)
                    } else {
                        (T::ZERO, rate)
                    }
                });
                match stop {
                    None => segments = [Segment { accel, ..first }; 4],
                    Some((duration, _)) if duration <= T::ZERO => {}
                    Some((duration, target)) => {
                        let ramp = Segment { accel, ..first };
                        let (end_value, _) = ramp.end_state(duration);
                        let coast = Segment {
                            start: duration,
                            value: end_value,
                            rate: target,
                            accel: T::ZERO,
                        };
                        segments = [ramp, coast, coast, coast];
                    }
                }
            }
            Primitive::Exponential { gain, until_rate } => {
                // The growth runs while rho' moves from `rate` towards `until_rate` (same sign,
                // larger magnitude); its end time ln(until / rate) / gain is finite.
                let ratio = until_rate / rate;
                if rate != T::ZERO && ratio > T::ONE && ratio.is_finite() && gain > T::ZERO {
                    let duration = ratio.ln() / gain;
                    growth = gain;
                    let coast = Segment {
                        start: duration,
                        value: value + (until_rate - rate) / gain,
                        rate: until_rate,
                        accel: T::ZERO,
                    };
                    segments = [first, coast, coast, coast];
                }
            }
            Primitive::Trapezoid {
                peak_rate,
                accel,
                duration,
            } => {
                let magnitude = accel.abs();
                let up_accel = (peak_rate - rate).sign() * magnitude;
                let up_time = (peak_rate - rate).abs() / magnitude;
                let down_time = peak_rate.abs() / magnitude;
                let coast_time = (duration - up_time - down_time).max(T::ZERO);
                let up = Segment {
                    accel: up_accel,
                    ..first
                };
                let coast_start = up_time;
                let (coast_value, _) = up.end_state(coast_start);
                let coast = Segment {
                    start: coast_start,
                    value: coast_value,
                    rate: peak_rate,
                    accel: T::ZERO,
                };
                let down_start = coast_start + coast_time;
                let (down_value, _) = coast.end_state(down_start);
                let down = Segment {
                    start: down_start,
                    value: down_value,
                    rate: peak_rate,
                    accel: -peak_rate.sign() * magnitude,
                };
                let hold_start = down_start + down_time;
                let (hold_value, _) = down.end_state(hold_start);
                let hold = Segment {
                    start: hold_start,
                    value: hold_value,
                    rate: T::ZERO,
                    accel: T::ZERO,
                };
                segments = [up, coast, down, hold];
            }
        }
        Self {
            origin_nanos,
            segments,
            growth,
        }
    }

    /// The instant the law started, ns.
    #[must_use]
    pub fn origin_nanos(&self) -> i64 {
        self.origin_nanos
    }

    /// Samples the law at `now_nanos`: `(rho, rho', rho'', 0, 0)`. Times before the origin
    /// extrapolate the first segment.
    #[must_use]
    pub fn sample(&self, now_nanos: i64) -> TimeLawSample<T> {
        let elapsed = T::from_nanos(now_nanos.saturating_sub(self.origin_nanos));
        let [first, second, third, fourth] = self.segments;
        // Segments are in time order; pick the last one that has started.
        let segment = if elapsed >= fourth.start {
            fourth
        } else if elapsed >= third.start {
            third
        } else if elapsed >= second.start {
            second
        } else if self.growth > T::ZERO {
            // Exponential growth; `elapsed` is below the growth's finite end time here.
            let k = self.growth;
            let rate = first.rate * (k * elapsed).exp();
            return TimeLawSample {
                value: first.value + (rate - first.rate) / k,
                rate,
                accel: k * rate,
                jerk: k * k * rate,
                snap: k * k * k * rate,
            };
        } else {
            first
        };
        let (value, rate) = segment.end_state(elapsed);
        TimeLawSample {
            value,
            rate,
            accel: segment.accel,
            jerk: T::ZERO,
            snap: T::ZERO,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SECOND: i64 = 1_000_000_000;

    #[test]
    fn accelerate_until_rate_then_coast() {
        let law = TimeLaw::start(
            10 * SECOND,
            0.0_f64,
            0.0,
            Primitive::Accelerate {
                accel: 2.0,
                until_rate: Some(1.0),
            },
        );
        let at = |t: f64| law.sample((t * 1e9) as i64);
        assert_eq!(at(10.0).value, 0.0);
        let ramp = at(10.25);
        assert!((ramp.rate - 0.5).abs() < 1e-12 && (ramp.value - 0.0625).abs() < 1e-12);
        assert_eq!(ramp.accel, 2.0);
        let coast = at(12.5);
        assert!((coast.rate - 1.0).abs() < 1e-12 && coast.accel == 0.0);
        // 0.25 m during the ramp, then 2 s at 1 m/s.
        assert!((coast.value - 2.25).abs() < 1e-12);
    }

    #[test]
    fn already_past_the_target_rate_coasts_at_once() {
        let law = TimeLaw::start(
            0,
            1.0_f64,
            -0.8,
            Primitive::Accelerate {
                accel: -5.0,
                until_rate: Some(-0.5),
            },
        );
        let sample = law.sample(SECOND);
        assert_eq!(sample.accel, 0.0);
        assert!((sample.rate + 0.8).abs() < 1e-12);
        assert!((sample.value - 0.2).abs() < 1e-12);
    }

    #[test]
    fn trapezoid_reaches_peak_and_stops_on_time() {
        let law = TimeLaw::start(
            0,
            2.0_f64,
            0.0,
            Primitive::Trapezoid {
                peak_rate: 0.1,
                accel: 0.1,
                duration: 6.0,
            },
        );
        let at = |t: f64| law.sample((t * 1e9) as i64);
        assert!((at(0.5).rate - 0.05).abs() < 1e-12);
        assert!((at(3.0).rate - 0.1).abs() < 1e-12);
        assert!((at(5.5).rate - 0.05).abs() < 1e-12);
        let end = at(6.0);
        assert!(end.rate.abs() < 1e-12);
        // Area under the trapezoid: 0.1 * (6 + 4) / 2 = 0.5 m.
        assert!((end.value - 2.5).abs() < 1e-12);
        let later = at(9.0);
        assert_eq!(later.rate, 0.0);
        assert!((later.value - 2.5).abs() < 1e-12);
    }

    #[test]
    fn negative_trapezoid_retreats_and_holds() {
        let law = TimeLaw::start(
            0,
            4.0_f32,
            0.0,
            Primitive::Trapezoid {
                peak_rate: -0.5,
                accel: 2.0,
                duration: 3.0,
            },
        );
        let end = law.sample(4 * SECOND);
        assert_eq!(end.rate, 0.0);
        // 0.5 * (3 + 2.5) / 2 = 1.375 m back.
        assert!((end.value - 2.625).abs() < 1e-5);
    }

    #[test]
    fn exponential_rate_grows_with_distance_then_coasts() {
        let law = TimeLaw::start(
            0,
            4.0_f64,
            0.02,
            Primitive::Exponential {
                gain: 1.5,
                until_rate: 0.4,
            },
        );
        let end = (0.4_f64 / 0.02).ln() / 1.5;
        for t in [0.0, 0.5, 1.0, 1.9] {
            let q = law.sample((t * 1e9) as i64);
            assert!(
                (q.rate - 0.02 * (1.5 * t).exp()).abs() < 1e-12,
                "{t}: {q:?}"
            );
            // rho'' / rho' = gain, and the rate is linear in the distance travelled.
            assert!((q.accel / q.rate - 1.5).abs() < 1e-12);
            assert!((q.jerk / q.accel - 1.5).abs() < 1e-12);
            assert!((q.rate - (0.02 + 1.5 * (q.value - 4.0))).abs() < 1e-12);
        }
        let coast = law.sample(((end + 1.0) * 1e9) as i64);
        assert_eq!(coast.accel, 0.0);
        assert_eq!(coast.jerk, 0.0);
        assert!((coast.rate - 0.4).abs() < 1e-12);
        assert!((coast.value - (4.0 + 0.38 / 1.5 + 0.4)).abs() < 1e-9);
        // Continuous at the switch.
        let before = law.sample((end * 1e9) as i64 - 1);
        assert!((before.value - (4.0 + 0.38 / 1.5)).abs() < 1e-9);
    }

    #[test]
    fn exponential_without_a_rate_to_grow_coasts() {
        for start_rate in [0.0, -0.1, 0.5] {
            let law = TimeLaw::start(
                0,
                1.0_f64,
                start_rate,
                Primitive::Exponential {
                    gain: 2.0,
                    until_rate: 0.4,
                },
            );
            let q = law.sample(SECOND);
            assert_eq!(q.accel, 0.0);
            assert_eq!(q.rate, start_rate);
        }
    }
}
