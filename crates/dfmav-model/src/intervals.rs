//! What the controller is told it does not know exactly (SPEC 13): intervals around its nominal
//! values, over which the designs made from the model must hold.

use core::fmt;

use crate::{Params, Real};

/// A closed interval `[lower, upper]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Interval<T> {
    /// The lower end.
    pub lower: T,
    /// The upper end.
    pub upper: T,
}

impl<T: Real> Interval<T> {
    /// `[lower, upper]`.
    #[must_use]
    pub const fn new(lower: T, upper: T) -> Self {
        Self { lower, upper }
    }

    /// `value * [1 - spread, 1 + spread]`.
    #[must_use]
    pub fn relative(value: T, spread: T) -> Self {
        Self::new(value * (T::ONE - spread), value * (T::ONE + spread))
    }

    /// `upper - lower`.
    #[must_use]
    pub fn width(&self) -> T {
        self.upper - self.lower
    }

    /// `true` when `lower <= value <= upper`.
    #[must_use]
    pub fn contains(&self, value: T) -> bool {
        self.lower <= value && value <= self.upper
    }

    /// The point `fraction` of the way from `lower` to `upper`.
    #[must_use]
    pub fn at(&self, fraction: T) -> T {
        self.lower + self.width() * fraction
    }
}

/// The controller's intervals: where it believes the true wall, the wall's compliance and the
/// vehicle's mass to lie. Each holds the nominal value.
///
/// [`Intervals::around`] gives the defaults of SPEC 13: the wall within 0.1 m of its nominal
/// position (the paper's `[alpha_L, alpha_U]` = `[4.9, 5.1]` m), `k_e` and `k_d` each +-50 % and
/// the mass +-10 %.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Intervals<T> {
    /// `[alpha_L, alpha_U]`, the wall's horizontal position, m.
    pub wall_position: Interval<T>,
    /// The impact stiffness `k_e`, 1/s^2.
    pub impact_stiffness: Interval<T>,
    /// The impact damping `k_d`, 1/s.
    pub impact_damping: Interval<T>,
    /// The vehicle's mass `M`, kg.
    pub mass: Interval<T>,
}

/// How many values [`Intervals::to_array`] holds.
pub const INTERVAL_VALUES: usize = 8;

/// The intervals' names, in the order of [`Intervals::to_array`] (lower, then upper, of each).
pub const INTERVAL_NAMES: [&str; 4] = [
    "wall_position",
    "impact_stiffness",
    "impact_damping",
    "mass",
];

/// The default half-width of the wall interval, m (the paper's `[4.9, 5.1]` around 5).
pub const DEFAULT_WALL_HALF_WIDTH: f64 = 0.1;
/// The default relative half-width of the compliance intervals (`k_e`, `k_d`).
pub const DEFAULT_COMPLIANCE_SPREAD: f64 = 0.5;
/// The default relative half-width of the mass interval.
pub const DEFAULT_MASS_SPREAD: f64 = 0.1;

impl<T: Real> Intervals<T> {
    /// The defaults of SPEC 13 around `nominal`.
    #[must_use]
    pub fn around(nominal: &Params<T>) -> Self {
        let half = T::lit(DEFAULT_WALL_HALF_WIDTH);
        let compliance = T::lit(DEFAULT_COMPLIANCE_SPREAD);
        Self {
            wall_position: Interval::new(
                nominal.wall_position - half,
                nominal.wall_position + half,
            ),
            impact_stiffness: Interval::relative(nominal.impact_stiffness, compliance),
            impact_damping: Interval::relative(nominal.impact_damping, compliance),
            mass: Interval::relative(nominal.mass, T::lit(DEFAULT_MASS_SPREAD)),
        }
    }

    /// No uncertainty: every interval the nominal value alone.
    #[must_use]
    pub fn exact(nominal: &Params<T>) -> Self {
        let point = |v: T| Interval::new(v, v);
        Self {
            wall_position: point(nominal.wall_position),
            impact_stiffness: point(nominal.impact_stiffness),
            impact_damping: point(nominal.impact_damping),
            mass: point(nominal.mass),
        }
    }

    /// The intervals with their nominal values, in the order of [`INTERVAL_NAMES`].
    fn with_nominal(&self, nominal: &Params<T>) -> [(&'static str, Interval<T>, T); 4] {
        [
            ("wall_position", self.wall_position, nominal.wall_position),
            (
                "impact_stiffness",
                self.impact_stiffness,
                nominal.impact_stiffness,
            ),
            (
                "impact_damping",
                self.impact_damping,
                nominal.impact_damping,
            ),
            ("mass", self.mass, nominal.mass),
        ]
    }

    /// Checks that every end is finite, each interval holds its nominal value, and the
    /// compliance and mass intervals are positive.
    ///
    /// # Errors
    /// The first offending interval, by name, and what is wrong with it.
    pub fn validate(&self, nominal: &Params<T>) -> Result<(), IntervalError> {
        for (name, interval, value) in self.with_nominal(nominal) {
            let kind = if !interval.lower.is_finite() || !interval.upper.is_finite() {
                IntervalErrorKind::NotFinite
            } else if interval.lower > interval.upper {
                IntervalErrorKind::Reversed
            } else if !interval.contains(value) {
                IntervalErrorKind::MissesNominal
            } else if name != "wall_position" && interval.lower <= T::ZERO {
                IntervalErrorKind::NotPositive
            } else {
                continue;
            };
            return Err(IntervalError { name, kind });
        }
        Ok(())
    }

    /// Every end, in the order of [`INTERVAL_NAMES`]: the lower, then the upper, of each.
    #[must_use]
    pub fn to_array(&self) -> [T; INTERVAL_VALUES] {
        [
            self.wall_position.lower,
            self.wall_position.upper,
            self.impact_stiffness.lower,
            self.impact_stiffness.upper,
            self.impact_damping.lower,
            self.impact_damping.upper,
            self.mass.lower,
            self.mass.upper,
        ]
    }

    /// The intervals of `values`, in the order of [`Intervals::to_array`].
    #[must_use]
    pub fn from_array(values: [T; INTERVAL_VALUES]) -> Self {
        let [wl, wu, sl, su, dl, du, ml, mu] = values;
        Self {
            wall_position: Interval::new(wl, wu),
            impact_stiffness: Interval::new(sl, su),
            impact_damping: Interval::new(dl, du),
            mass: Interval::new(ml, mu),
        }
    }
}

impl Interval<f32> {
    const fn from_bits(lower: u32, upper: u32) -> Self {
        Self {
            lower: f32::from_bits(lower),
            upper: f32::from_bits(upper),
        }
    }
}

impl Intervals<f32> {
    /// The intervals of `bits`, `f32` bit patterns in the order of [`Intervals::to_array`]: for
    /// constants a build script generates.
    #[must_use]
    pub const fn from_bits(bits: [u32; INTERVAL_VALUES]) -> Self {
        let [wl, wu, sl, su, dl, du, ml, mu] = bits;
        Self {
            wall_position: Interval::from_bits(wl, wu),
            impact_stiffness: Interval::from_bits(sl, su),
            impact_damping: Interval::from_bits(dl, du),
            mass: Interval::from_bits(ml, mu),
        }
    }
}

impl<T: Copy> Intervals<T> {
    /// Every end through `f` (a change of precision, say).
    #[must_use]
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> Intervals<U> {
        let mut interval = |i: Interval<T>| Interval {
            lower: f(i.lower),
            upper: f(i.upper),
        };
        Intervals {
            wall_position: interval(self.wall_position),
            impact_stiffness: interval(self.impact_stiffness),
            impact_damping: interval(self.impact_damping),
            mass: interval(self.mass),
        }
    }
}

/// An interval that [`Intervals::validate`] rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IntervalError {
    /// The interval's name ([`INTERVAL_NAMES`]), which is also the nominal parameter it bounds.
    pub name: &'static str,
    /// What is wrong with it.
    pub kind: IntervalErrorKind,
}

/// What is wrong with an interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum IntervalErrorKind {
    /// An end is `NaN` or infinite.
    NotFinite,
    /// The lower end is above the upper one.
    Reversed,
    /// The nominal value lies outside the interval.
    MissesNominal,
    /// A compliance or mass interval reaches 0 or below.
    NotPositive,
}

impl fmt::Display for IntervalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = self.name;
        match self.kind {
            IntervalErrorKind::NotFinite => write!(f, "the `{name}` interval must be finite"),
            IntervalErrorKind::Reversed => {
                write!(f, "the `{name}` interval's lower end exceeds its upper end")
            }
            IntervalErrorKind::MissesNominal => {
                write!(f, "the `{name}` interval must hold the nominal `{name}`")
            }
            IntervalErrorKind::NotPositive => {
                write!(f, "the `{name}` interval must stay above 0")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_spec_13s() {
        let nominal = Params::<f64>::paper_nominal();
        let intervals = Intervals::around(&nominal);
        assert_eq!(intervals.validate(&nominal), Ok(()));
        assert!((intervals.wall_position.lower - 4.9).abs() < 1e-12);
        assert!((intervals.wall_position.upper - 5.1).abs() < 1e-12);
        assert_eq!(intervals.impact_stiffness, Interval::new(800.0, 2400.0));
        assert_eq!(intervals.impact_damping, Interval::new(25.0, 75.0));
        assert!((intervals.mass.lower - 1.35).abs() < 1e-12);
        assert!((intervals.mass.upper - 1.65).abs() < 1e-12);
        assert_eq!(Intervals::from_array(intervals.to_array()), intervals);
        let exact = Intervals::exact(&nominal);
        assert_eq!(exact.validate(&nominal), Ok(()));
        assert_eq!(exact.mass.width(), 0.0);
    }

    #[test]
    fn validate_names_the_interval_and_the_fault() {
        let nominal = Params::<f64>::paper_nominal();
        let good = Intervals::around(&nominal);
        let mut bad = good;
        bad.wall_position = Interval::new(5.01, 5.1);
        assert_eq!(
            bad.validate(&nominal),
            Err(IntervalError {
                name: "wall_position",
                kind: IntervalErrorKind::MissesNominal
            })
        );
        let mut bad = good;
        bad.mass.upper = f64::NAN;
        assert_eq!(
            bad.validate(&nominal).unwrap_err().kind,
            IntervalErrorKind::NotFinite
        );
        let mut bad = good;
        bad.impact_damping = Interval::new(60.0, 40.0);
        assert_eq!(
            bad.validate(&nominal).unwrap_err().kind,
            IntervalErrorKind::Reversed
        );
        let mut bad = good;
        bad.impact_stiffness.lower = 0.0;
        assert_eq!(
            bad.validate(&nominal).unwrap_err(),
            IntervalError {
                name: "impact_stiffness",
                kind: IntervalErrorKind::NotPositive
            }
        );
        // A wall interval may lie left of 0.
        let mut shifted = nominal;
        shifted.wall_position = -0.05;
        assert_eq!(Intervals::around(&shifted).validate(&shifted), Ok(()));
    }
}
