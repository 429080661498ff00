//! The float precision a flight computer computes in, and the one conversion of a
//! configuration from the simulator's `f64` to it ([`Config::cast`], [`Plan::cast`]; nalgebra's
//! `cast` shape): every real rounded once, to nearest (`f64 as f32`), everything else copied.
//! The link's handshake hashes what this gives, so the simulator and a firmware image that
//! both cast agree bit for bit.

use dfmav_model::Real;

use crate::{
    Config, ContactGains, EstimatorConfig, FreeFlightGains, MeasurementLimits, Phase, Plan,
    Primitive, Shape, Source, Trigger,
};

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
            free_flight: free_flight_as(&config.free_flight),
            contact: ContactGains {
                stiffness: U::lit(config.contact.stiffness),
                rate_weight: U::lit(config.contact.rate_weight),
                pitch_margin: U::lit(config.contact.pitch_margin),
            },
            plan: config.plan.cast(),
            period_nanos: config.period_nanos,
            limits: MeasurementLimits {
                position: U::lit(config.limits.position),
                speed: U::lit(config.limits.speed),
                pitch: U::lit(config.limits.pitch),
                pitch_rate: U::lit(config.limits.pitch_rate),
            },
            latency_ticks: config.latency_ticks,
            estimator: config.estimator.map(|e| EstimatorConfig {
                fix_every: e.fix_every,
                fix_latency: e.fix_latency,
                gyro_noise: U::lit(e.gyro_noise),
                accel_noise: U::lit(e.accel_noise),
                gyro_bias_walk: U::lit(e.gyro_bias_walk),
                accel_bias_walk: U::lit(e.accel_bias_walk),
                accel_range: U::lit(e.accel_range),
                fix_position_noise: U::lit(e.fix_position_noise),
                fix_pitch_noise: U::lit(e.fix_pitch_noise),
                initial_speed: U::lit(e.initial_speed),
                initial_gyro_bias: U::lit(e.initial_gyro_bias),
                initial_accel_bias: U::lit(e.initial_accel_bias),
                contact_position_noise: U::lit(e.contact_position_noise),
                contact_speed_noise: U::lit(e.contact_speed_noise),
                impact_speed_noise: U::lit(e.impact_speed_noise),
                gate: U::lit(e.gate),
                max_rejections: e.max_rejections,
                max_position_sigma: U::lit(e.max_position_sigma),
            }),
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

fn free_flight_as<T: Real>(g: &FreeFlightGains<f64>) -> FreeFlightGains<T> {
    FreeFlightGains {
        height_gain: T::lit(g.height_gain),
        height_rate_gain: T::lit(g.height_rate_gain),
        attitude_gain: T::lit(g.attitude_gain),
        attitude_rate_weight: T::lit(g.attitude_rate_weight),
        position_level: T::lit(g.position_level),
        velocity_level: T::lit(g.velocity_level),
        position_gain: T::lit(g.position_gain),
        velocity_gain: T::lit(g.velocity_gain),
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
