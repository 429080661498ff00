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

/// One segment of constant jerk: starts `start` seconds after the law's origin.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment<T> {
    start: T,
    value: T,
    rate: T,
    accel: T,
    jerk: T,
}

impl<T: Real> Segment<T> {
    /// The segment's sample at `at` (s after the law's origin); `growth`, when positive, makes
    /// it the exponential growth `rho'' = growth rho'` from its start rate instead.
    #[inline]
    fn at(&self, at: T, growth: T) -> TimeLawSample<T> {
        let dt = at - self.start;
        if growth > T::ZERO {
            let k = growth;
            let rate = self.rate * (k * dt).exp();
            return TimeLawSample {
                value: self.value + (rate - self.rate) / k,
                rate,
                accel: k * rate,
                jerk: k * k * rate,
                snap: k * k * k * rate,
            };
        }
        let half = T::HALF * dt;
        let third = T::lit(1.0 / 3.0) * dt;
        TimeLawSample {
            value: self.value + dt * (self.rate + half * (self.accel + third * self.jerk)),
            rate: self.rate + dt * (self.accel + half * self.jerk),
            accel: self.accel + dt * self.jerk,
            jerk: self.jerk,
            snap: T::ZERO,
        }
    }
}

/// Segments a law can hold: a jerk-limited trapezoid has seven, then its tail.
const SEGMENTS: usize = 8;

/// No exponential segment ([`TimeLaw::growth_at`]).
const NO_GROWTH: u8 = u8::MAX;

/// Lays a law out in place, segment by segment from its start: acceleration ramps at the jerk
/// limit (instant without one), holds, and the rate changes between them, each in closed form.
struct Builder<'a, T> {
    law: &'a mut TimeLaw<T>,
    len: usize,
    /// Where the law is at the end of the last segment: time, value, rate, acceleration.
    end: Segment<T>,
    jerk: Option<T>,
}

impl<T: Real> Builder<'_, T> {
    /// Appends a segment that starts at the end, with `jerk` (and `growth`, for an exponential
    /// one), for `duration` s, and moves the end past it.
    fn push(&mut self, jerk: T, growth: T, duration: T) {
        let segment = Segment { jerk, ..self.end };
        if let Some(slot) = self.law.segments.get_mut(self.len) {
            *slot = segment;
            if growth > T::ZERO {
                self.law.growth = growth;
                self.law.growth_at = u8::try_from(self.len).unwrap_or(NO_GROWTH);
            }
            self.len += 1;
        }
        let end = segment.at(segment.start + duration, growth);
        self.end = Segment {
            start: segment.start + duration,
            value: end.value,
            rate: end.rate,
            accel: end.accel,
            jerk: T::ZERO,
        };
    }

    /// The acceleration to `target` at the jerk limit (at once without one).
    fn ramp_to(&mut self, target: T) {
        let gap = target - self.end.accel;
        if let Some(limit) = self.jerk
            && gap != T::ZERO
        {
            self.push(gap.sign() * limit, T::ZERO, gap.abs() / limit);
        }
        // Exactly the target, whatever the rounding of the ramp's end.
        self.end.accel = target;
    }

    /// The current acceleration for `duration` s.
    fn hold(&mut self, duration: T) {
        if duration > T::ZERO {
            self.push(T::ZERO, T::ZERO, duration);
        }
    }

    /// From the current rate and acceleration to `target` rate at zero acceleration, with
    /// accelerations of at most `peak` in magnitude (SPEC 9's "`rho''` = a until `rho'` = v",
    /// jerk-limited: ramp, hold, ramp). A rate the ramps cannot reach without overshooting at
    /// this jerk (an entry acceleration away from the target, too large to turn in time) ends
    /// that acceleration first (a ramp to zero, past the target) and then comes back to it: the
    /// law always ends at its target rate, so its course is continuous in the entry's rate
    /// and acceleration.
    fn reach(&mut self, target: T, peak: T) {
        let Some(limit) = self.jerk else {
            let gap = target - self.end.rate;
            let full = gap.sign() * peak;
            self.ramp_to(full);
            if full != T::ZERO {
                self.hold(gap / full);
            }
            self.ramp_to(T::ZERO);
            self.end.rate = target;
            return;
        };
        let twice = T::TWO * limit;
        // At most twice: the second pass starts at zero acceleration, which always reaches.
        for _ in 0..2 {
            let gap = target - self.end.rate;
            let direction = gap.sign();
            let full = direction * peak;
            let a = self.end.accel;
            // The rate the two ramps alone (to `full`, then to zero) change.
            let ramps = ((a + full) * (full - a).abs() + full * full.abs()) / twice;
            if gap == T::ZERO {
                self.ramp_to(T::ZERO);
                return;
            } else if direction * (gap - ramps) >= T::ZERO {
                self.ramp_to(full);
                self.hold((gap - ramps) / full);
                self.ramp_to(T::ZERO);
                return;
            } else if direction * a <= T::ZERO || a * a <= twice * gap.abs() {
                // A lower peak, with no hold: 2 P^2 - a^2 = 2 J |gap|.
                let lower = direction * (T::HALF * (twice * gap.abs() + a * a)).sqrt();
                self.ramp_to(lower.max(-peak).min(peak));
                self.ramp_to(T::ZERO);
                return;
            }
            self.ramp_to(T::ZERO);
        }
    }

    /// The time `reach` takes from `rate` at zero acceleration to rest, s.
    fn stop_time(&self, rate: T, peak: T) -> T {
        let speed = rate.abs();
        match self.jerk {
            None => speed / peak,
            Some(limit) if speed >= peak * peak / limit => speed / peak + peak / limit,
            Some(limit) => T::TWO * (speed / limit).sqrt(),
        }
    }

    /// The segments laid out, then the last state held for ever. Unused slots repeat the
    /// tail, so that a sample scans a fixed number of them.
    fn finish(self) {
        let tail = self.end;
        for slot in self.law.segments.iter_mut().skip(self.len) {
            *slot = tail;
        }
    }
}

/// A running time law: at most eight segments of constant jerk (one of them may be an
/// exponential growth), the last one unbounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeLaw<T> {
    origin_nanos: i64,
    segments: [Segment<T>; SEGMENTS],
    /// `rho'' / rho'` of the exponential segment, 1/s.
    growth: T,
    /// Which segment grows exponentially ([`NO_GROWTH`]: none).
    growth_at: u8,
}

impl<T: Real> TimeLaw<T> {
    /// A law at rest at `value` from `origin_nanos`.
    #[must_use]
    pub fn at_rest(origin_nanos: i64, value: T) -> Self {
        Self::start(origin_nanos, value, T::ZERO, Primitive::Coast)
    }

    /// Starts `primitive` at `origin_nanos` (time in nanoseconds on the controller's clock) from
    /// `rho = value`, `rho' = rate`, its acceleration changing at once (the paper's laws).
    #[must_use]
    pub fn start(origin_nanos: i64, value: T, rate: T, primitive: Primitive<T>) -> Self {
        Self::start_limited(origin_nanos, (value, rate, T::ZERO), primitive, None)
    }

    /// Starts `primitive` at `origin_nanos` from `(rho, rho', rho'')` = `start`. With a jerk
    /// limit every change of `rho''` is a ramp at that jerk, from the start acceleration on
    /// (SPEC 13: no steps within a phase); without one the acceleration changes at once and the
    /// start acceleration is not used.
    #[must_use]
    pub fn start_limited(
        origin_nanos: i64,
        start: (T, T, T),
        primitive: Primitive<T>,
        jerk: Option<T>,
    ) -> Self {
        let first = Segment {
            start: T::ZERO,
            value: start.0,
            rate: start.1,
            accel: T::ZERO,
            jerk: T::ZERO,
        };
        let mut law = Self {
            origin_nanos,
            segments: [first; SEGMENTS],
            growth: T::ZERO,
            growth_at: NO_GROWTH,
        };
        law.restart(origin_nanos, start, primitive, jerk);
        law
    }

    /// [`TimeLaw::start_limited`] in place (a flight computer's supervisor keeps one law and
    /// lays each phase's out over it, without a second copy on its stack).
    pub fn restart(
        &mut self,
        origin_nanos: i64,
        (value, rate, accel): (T, T, T),
        primitive: Primitive<T>,
        jerk: Option<T>,
    ) {
        let jerk = jerk.filter(|j| j.is_finite() && *j > T::ZERO);
        self.origin_nanos = origin_nanos;
        self.growth = T::ZERO;
        self.growth_at = NO_GROWTH;
        let end = Segment {
            start: T::ZERO,
            value,
            rate,
            // Without a jerk limit the law starts at its primitive's acceleration at once.
            accel: if jerk.is_some() { accel } else { T::ZERO },
            jerk: T::ZERO,
        };
        let mut law = Builder {
            law: self,
            len: 0,
            end,
            jerk,
        };
        match primitive {
            Primitive::Coast => law.ramp_to(T::ZERO),
            Primitive::Accelerate {
                accel,
                until_rate: None,
            } => law.ramp_to(accel),
            Primitive::Accelerate {
                accel,
                until_rate: Some(target),
            } => {
                if (target - rate) * accel > T::ZERO {
                    law.reach(target, accel.abs());
                } else {
                    // Already at or past the target in the direction of `accel`: coast, once
                    // the entry's acceleration has ramped out. If that ramp brings the rate
                    // back short of the target, the law accelerates to it after all: its
                    // course is continuous in the entry's rate.
                    law.ramp_to(T::ZERO);
                    if (target - law.end.rate) * accel > T::ZERO {
                        law.reach(target, accel.abs());
                    }
                }
            }
            Primitive::Exponential { gain, until_rate } => {
                // The growth runs while rho' moves from `rate` towards `until_rate` (same sign,
                // larger magnitude); its end time ln(until / rate) / gain is finite.
                let ratio = until_rate / rate;
                if rate != T::ZERO && ratio > T::ONE && ratio.is_finite() && gain > T::ZERO {
                    // Into the growth's acceleration, then grow from the rate the ramp left.
                    law.ramp_to(gain * rate);
                    let ratio = until_rate / law.end.rate;
                    if ratio > T::ONE && ratio.is_finite() {
                        law.push(T::ZERO, gain, ratio.ln() / gain);
                    }
                    law.ramp_to(T::ZERO);
                    if jerk.is_none() {
                        law.end.rate = until_rate;
                    }
                } else {
                    law.ramp_to(T::ZERO);
                }
            }
            Primitive::Trapezoid {
                peak_rate,
                accel,
                duration,
            } => {
                let magnitude = accel.abs();
                law.reach(peak_rate, magnitude);
                let down = law.stop_time(peak_rate, magnitude);
                law.hold(duration - law.end.start - down);
                law.reach(T::ZERO, magnitude);
                law.end.rate = T::ZERO;
            }
        }
        law.finish();
    }

    /// The instant the law started, ns.
    #[must_use]
    pub fn origin_nanos(&self) -> i64 {
        self.origin_nanos
    }

    /// Samples the law at `now_nanos`: `(rho, rho', rho'', rho''', rho'''')`. Times before the
    /// origin extrapolate the first segment.
    #[must_use]
    pub fn sample(&self, now_nanos: i64) -> TimeLawSample<T> {
        let elapsed = T::from_nanos(now_nanos.saturating_sub(self.origin_nanos));
        // Segments are in time order; the last one that has started (a fixed scan).
        let mut index = 0;
        for (k, segment) in self.segments.iter().enumerate() {
            if elapsed >= segment.start {
                index = k;
            }
        }
        let growth = if usize::from(self.growth_at) == index {
            self.growth
        } else {
            T::ZERO
        };
        let [first, ..] = &self.segments;
        self.segments
            .get(index)
            .unwrap_or(first)
            .at(elapsed, growth)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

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
    /// Samples every millisecond from `from` to `to` s.
    fn samples(law: &TimeLaw<f64>, from: f64, to: f64) -> std::vec::Vec<TimeLawSample<f64>> {
        let steps = ((to - from) * 1000.0).round() as i64;
        (0..=steps)
            .map(|k| law.sample((from * 1e9) as i64 + k * 1_000_000))
            .collect()
    }

    /// The acceleration never steps (at most `jerk` per ms, and `slack`), and the jerk is
    /// within `jerk`.
    fn assert_jerk_limited(law: &TimeLaw<f64>, jerk: f64, to: f64) {
        assert_jerk_limited_within(law, jerk, to, 1e-9);
    }

    fn assert_jerk_limited_within(law: &TimeLaw<f64>, jerk: f64, to: f64, slack: f64) {
        let samples = samples(law, 0.0, to);
        for pair in samples.windows(2) {
            let step = (pair[1].accel - pair[0].accel).abs();
            assert!(step <= jerk * 1e-3 + slack, "{pair:?}");
            assert!(pair[0].jerk.abs() <= jerk + 1e-12, "{pair:?}");
        }
    }

    #[test]
    fn a_jerk_limited_acceleration_ramps_in_and_out_and_meets_its_rate() {
        // From rest to 1 m/s at up to 2 m/s^2, jerk 10: ramp 0.2 s, hold 0.3 s, ramp 0.2 s.
        let law = TimeLaw::start_limited(
            0,
            (0.0_f64, 0.0, 0.0),
            Primitive::Accelerate {
                accel: 2.0,
                until_rate: Some(1.0),
            },
            Some(10.0),
        );
        assert_jerk_limited(&law, 10.0, 3.0);
        let at = |t: f64| law.sample((t * 1e9) as i64);
        assert!((at(0.1).accel - 1.0).abs() < 1e-12);
        assert!((at(0.35).accel - 2.0).abs() < 1e-12);
        let end = at(0.7);
        assert!(
            (end.rate - 1.0).abs() < 1e-12 && end.accel.abs() < 1e-12,
            "{end:?}"
        );
        // The same distance as the paper's law after the ramps: 0.35 m by 0.7 s, then 1 m/s.
        assert!((at(2.7).value - end.value - 2.0).abs() < 1e-9);
        assert!((end.value - 0.35).abs() < 1e-9, "{end:?}");
        // A short change of rate: a lower peak, no hold, still on the rate.
        let short = TimeLaw::start_limited(
            0,
            (0.0_f64, 0.0, 0.0),
            Primitive::Accelerate {
                accel: 2.0,
                until_rate: Some(0.1),
            },
            Some(10.0),
        );
        assert_jerk_limited(&short, 10.0, 1.0);
        let end = short.sample(SECOND);
        assert!(
            (end.rate - 0.1).abs() < 1e-12 && end.accel == 0.0,
            "{end:?}"
        );
        let peak = samples(&short, 0.0, 1.0)
            .iter()
            .map(|s| s.accel)
            .fold(0.0, f64::max);
        assert!((peak - 1.0).abs() < 0.011, "sqrt(J |dv|) = 1: {peak}");
    }

    #[test]
    fn a_jerk_limited_law_starts_from_the_acceleration_it_is_given() {
        // Entered at 0.5 m/s^2 (the acceleration whose theta* is the vehicle's), coasting: the
        // acceleration ramps to zero, not steps.
        let law = TimeLaw::start_limited(0, (1.0_f64, -0.5, 0.5), Primitive::Coast, Some(2.0));
        assert_eq!(law.sample(0).accel, 0.5);
        assert_jerk_limited(&law, 2.0, 1.0);
        let end = law.sample(SECOND);
        // 0.25 s of ramp: the rate rises by 0.5 * 0.25 / 2.
        assert!(
            (end.rate - (-0.5 + 0.0625)).abs() < 1e-12 && end.accel == 0.0,
            "{end:?}"
        );
        // Past its target in the direction of the acceleration: it coasts, also by a ramp.
        let past = TimeLaw::start_limited(
            0,
            (1.0_f64, -0.8, -1.0),
            Primitive::Accelerate {
                accel: -5.0,
                until_rate: Some(-0.5),
            },
            Some(10.0),
        );
        assert_jerk_limited(&past, 10.0, 1.0);
        assert_eq!(past.sample(SECOND).accel, 0.0);
    }

    #[test]
    fn a_jerk_limited_law_ends_at_its_rate_whichever_side_of_it_it_is_entered() {
        // A rebound's recovery: entered near its target rate, -0.5 m/s, with the +0.5 m/s^2
        // that continues the previous theta*. Its course must not depend on which side of the
        // target the measured rate falls (a 0.2 mm/s difference once sent the paper run's
        // second approach 5 cm closer to the wall: the law coasted at -0.4745 m/s).
        let recovery = |rate: f64| {
            TimeLaw::start_limited(
                0,
                (4.67_f64, rate, 0.5),
                Primitive::Accelerate {
                    accel: -5.0,
                    until_rate: Some(-0.5),
                },
                Some(4.9),
            )
        };
        let ends: [TimeLawSample<f64>; 5] =
            [-0.4990, -0.4999, -0.5, -0.5001, -0.5010].map(|rate| {
                let law = recovery(rate);
                assert_jerk_limited(&law, 4.9, 2.0);
                law.sample(2 * SECOND)
            });
        for end in &ends {
            assert!(
                (end.rate + 0.5).abs() < 1e-12 && end.accel == 0.0,
                "{end:?}"
            );
        }
        // And the positions reached differ by about what the entry rates do, not by cm.
        let spread = ends.iter().map(|e| e.value).fold(f64::MIN, f64::max)
            - ends.iter().map(|e| e.value).fold(f64::MAX, f64::min);
        assert!(spread < 5e-3, "{spread}");
        // Without a jerk limit the ramp is a step: the old behaviour, coasting at the entry.
        let free = TimeLaw::start_limited(
            0,
            (4.67_f64, -0.5001, 0.0),
            Primitive::Accelerate {
                accel: -5.0,
                until_rate: Some(-0.5),
            },
            None,
        );
        assert_eq!(free.sample(SECOND).rate, -0.5001);
    }

    #[test]
    fn a_jerk_limited_trapezoid_ends_at_rest_on_time_and_the_exponential_ramps() {
        let law = TimeLaw::start_limited(
            0,
            (2.0_f64, 0.0, 0.0),
            Primitive::Trapezoid {
                peak_rate: 0.1,
                accel: 0.1,
                duration: 6.0,
            },
            Some(10.0),
        );
        assert_jerk_limited(&law, 10.0, 7.0);
        let end = law.sample(6 * SECOND);
        assert!(end.rate.abs() < 1e-12 && end.accel.abs() < 1e-12, "{end:?}");
        // The ramps' 0.01 s keep the area within 1 mm of the paper's 0.5 m.
        assert!((end.value - 2.5).abs() < 1e-3, "{end:?}");
        assert!((law.sample(3 * SECOND).rate - 0.1).abs() < 1e-12);
        let grow = TimeLaw::start_limited(
            0,
            (4.0_f64, 0.02, 0.0),
            Primitive::Exponential {
                gain: 1.5,
                until_rate: 0.4,
            },
            Some(10.0),
        );
        // The ramp into the growth aims at `gain * rate` at its start; the rate it gains on the
        // way leaves a step of the second order, 7e-5 m/s^2 here.
        assert_jerk_limited_within(&grow, 10.0, 4.0, 1e-4);
        // In the growth, rho'' / rho' is the gain.
        let q = grow.sample(SECOND);
        assert!((q.accel / q.rate - 1.5).abs() < 1e-12, "{q:?}");
        // The growth stops at 0.4 m/s; ramping its 0.6 m/s^2 out adds 0.6^2 / (2 J).
        let coast = grow.sample(5 * SECOND);
        assert!(
            coast.accel == 0.0 && (coast.rate - 0.418).abs() < 1e-9,
            "{coast:?}"
        );
    }
}
