//! The float precision a flight computer computes in, and the one conversion of a
//! configuration from the simulator's `f64` to it ([`Config::cast`], [`Plan::cast`]; nalgebra's
//! `cast` shape): every real rounded once, to nearest (`f64 as f32`), everything else copied.
//! The link's handshake hashes what this gives, so the simulator and a firmware image that
//! both cast agree bit for bit.

use dfmav_model::Real;

use crate::{Config, Phase, Plan, Primitive, Shape, Source, Trigger};

/// The float type the flight computer computes in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Precision {
    /// Double precision: the simulator's own type; conversions are the identity.
    #[default]
    F64,
    /// Single precision, as on a Cortex-M4F's FPU.
    F32,
}

impl Precision {
    /// `"f64"` or `"f32"`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        }
    }

    /// Bytes of one float on the wire: 8 or 4.
    #[must_use]
    pub const fn float_size(self) -> usize {
        match self {
            Self::F64 => 8,
            Self::F32 => 4,
        }
    }
}

impl core::fmt::Display for Precision {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl<const N: usize> Config<f64, N> {
    /// The configuration in precision `U`: every real rounded once to `U`.
    ///
    /// ```
    /// use dfmav_control::{Config, PAPER_PHASES, PAPER_PLAN_F64};
    /// let firmware: Config<f32, PAPER_PHASES> = Config::standard(PAPER_PLAN_F64, 1_000_000).cast();
    /// assert_eq!(firmware.validate(), Ok(()));
    /// ```
    #[must_use]
    pub fn cast<U: Real>(&self) -> Config<U, N> {
        let config = self;
        Config {
            params: config.params.map(U::lit),
            intervals: config.intervals.map(U::lit),
            free_flight: config.free_flight.map(U::lit),
            contact: config.contact.map(U::lit),
            plan: config.plan.cast(),
            period_nanos: config.period_nanos,
            limits: config.limits.map(U::lit),
            latency_ticks: config.latency_ticks,
            estimator: config.estimator.map(|e| e.map(U::lit)),
        }
    }
}

impl<const N: usize> Plan<f64, N> {
    /// The plan in precision `U`: every phase's reals rounded once to `U`.
    #[must_use]
    pub fn cast<U: Real>(&self) -> Plan<U, N> {
        self.map_phases(phase_as, self.max_jerk.map(U::lit))
    }
}

fn source_as<T: Real>(source: Source<f64>) -> Source<T> {
    match source {
        Source::Keep => Source::Keep,
        Source::Measured => Source::Measured,
        Source::Given(value) => Source::Given(T::lit(value)),
    }
}

fn shape_as<T: Real>(shape: Shape<f64>) -> Shape<T> {
    match shape {
        Shape::Lateral { height } => Shape::Lateral {
            height: source_as(height),
        },
        Shape::Slide { pitch } => Shape::Slide {
            pitch: source_as(pitch),
        },
        Shape::Rotate { height } => Shape::Rotate {
            height: source_as(height),
        },
    }
}

fn law_as<T: Real>(law: Primitive<f64>) -> Primitive<T> {
    match law {
        Primitive::Coast => Primitive::Coast,
        Primitive::Accelerate { accel, until_rate } => Primitive::Accelerate {
            accel: T::lit(accel),
            until_rate: until_rate.map(T::lit),
        },
        Primitive::Exponential { gain, until_rate } => Primitive::Exponential {
            gain: T::lit(gain),
            until_rate: T::lit(until_rate),
        },
        Primitive::Trapezoid {
            peak_rate,
            accel,
            duration,
        } => Primitive::Trapezoid {
            peak_rate: T::lit(peak_rate),
            accel: T::lit(accel),
            duration: T::lit(duration),
        },
    }
}

fn trigger_as<T: Real>(trigger: Trigger<f64>) -> Trigger<T> {
    match trigger {
        Trigger::Elapsed(nanos) => Trigger::Elapsed(nanos),
        Trigger::AtTime(nanos) => Trigger::AtTime(nanos),
        Trigger::ContactMade => Trigger::ContactMade,
        Trigger::Docked => Trigger::Docked,
        Trigger::Rebound => Trigger::Rebound,
        Trigger::ContactLost => Trigger::ContactLost,
        Trigger::WallDistanceBelow(d) => Trigger::WallDistanceBelow(T::lit(d)),
        Trigger::ValueBelow(v) => Trigger::ValueBelow(T::lit(v)),
        Trigger::ValueAbove(v) => Trigger::ValueAbove(T::lit(v)),
    }
}

fn phase_as<T: Real>(phase: &Phase<f64>) -> Phase<T> {
    Phase {
        name: phase.name,
        shape: shape_as(phase.shape),
        value: source_as(phase.value),
        rate: source_as(phase.rate),
        law: law_as(phase.law),
        triggers: phase
            .triggers
            .map(|slot| slot.map(|(trigger, next)| (trigger_as(trigger), next))),
    }
}
