//! The flight computer in the precision of `run.controller_precision`: its configuration
//! rounded from the scenario's `f64` values, and the simulator's side of its evaluations.
//!
//! The conversions are exactly those of the link ([`dfmav_link::narrow_frame`] before every
//! tick and interrupt, [`dfmav_link::widen_command`] after): an in-process run of a precision
//! and a link run of the same precision compute the same thing.

use dfmav_control::{
    Config, ContactGains, FaultFlags, FlightComputer, FreeFlightGains, MeasurementLimits, Phase,
    Plan, Primitive, SensorFrame, Shape, Source, Telemetry, Trigger,
};
use dfmav_link::{Precision, narrow_frame, widen_command, widen_telemetry};

use crate::link::LinkFailure;
use crate::link::client::RemoteComputer;
use dfmav_model::{Input, Params, Real};

use crate::sim::MAX_PHASES;

/// `config` in precision `T`: every real rounded to nearest ([`Real::lit`]; the identity for
/// `f64`), every integer (times, phase ids, counts) unchanged. The plan is rebuilt phase by
/// phase; the flight computer validates the result again.
#[must_use]
pub fn config_as<T: Real>(config: &Config<f64, MAX_PHASES>) -> Config<T, MAX_PHASES> {
    Config {
        params: params_as(&config.params),
        free_flight: free_flight_as(&config.free_flight),
        contact: ContactGains {
            stiffness: T::lit(config.contact.stiffness),
            rate_weight: T::lit(config.contact.rate_weight),
            pitch_margin: T::lit(config.contact.pitch_margin),
        },
        plan: plan_as(&config.plan),
        period_nanos: config.period_nanos,
        limits: MeasurementLimits {
            position: T::lit(config.limits.position),
            speed: T::lit(config.limits.speed),
            pitch: T::lit(config.limits.pitch),
            pitch_rate: T::lit(config.limits.pitch_rate),
        },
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

/// The vehicle parameters in precision `T`.
#[must_use]
pub fn params_as<T: Real>(p: &Params<f64>) -> Params<T> {
    Params {
        mass: T::lit(p.mass),
        gravity: T::lit(p.gravity),
        inertia: T::lit(p.inertia),
        arm_length: T::lit(p.arm_length),
        flap_arm_length: T::lit(p.flap_arm_length),
        arm_angle: T::lit(p.arm_angle),
        flap_arm_angle: T::lit(p.flap_arm_angle),
        flap_lift_gain: T::lit(p.flap_lift_gain),
        flap_torque_gain: T::lit(p.flap_torque_gain),
        ram_drag: T::lit(p.ram_drag),
        ram_drag_nominal: T::lit(p.ram_drag_nominal),
        wall_friction: T::lit(p.wall_friction),
        wall_friction_nominal: T::lit(p.wall_friction_nominal),
        coulomb_friction: T::lit(p.coulomb_friction),
        coulomb_speed: T::lit(p.coulomb_speed),
        thrust_min: T::lit(p.thrust_min),
        thrust_max: T::lit(p.thrust_max),
        flap_max: T::lit(p.flap_max),
        wall_position: T::lit(p.wall_position),
        wall_nominal: T::lit(p.wall_nominal),
        wall_lower: T::lit(p.wall_lower),
        wall_upper: T::lit(p.wall_upper),
        impact_stiffness: T::lit(p.impact_stiffness),
        impact_damping: T::lit(p.impact_damping),
        restitution: T::lit(p.restitution),
        energy_loss: T::lit(p.energy_loss),
        impact_window: T::lit(p.impact_window),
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

fn plan_as<T: Real>(plan: &Plan<f64, MAX_PHASES>) -> Plan<T, MAX_PHASES> {
    let mut converted = Plan::new();
    for phase in plan.phases() {
        // Same capacity, so every phase fits; a plan that overflowed stays invalid because
        // its source did not validate in the first place.
        let _ = converted.try_push(phase_as(phase));
    }
    converted.start = plan.start;
    converted.recovery = plan.recovery;
    converted.safe_free_flight = plan.safe_free_flight;
    converted.safe_contact = plan.safe_contact;
    converted.docked = plan.docked;
    converted.min_dwell_nanos = plan.min_dwell_nanos;
    converted.max_rebounds = plan.max_rebounds;
    converted
}

/// The simulator's flight computer: in process, in the precision the scenario asks for, or
/// at the other end of a link.
pub(crate) enum Onboard {
    /// Double precision (the default): no conversion at all.
    F64(Box<FlightComputer<f64, MAX_PHASES>>),
    /// Single precision: frames narrowed before, commands widened after.
    F32(Box<FlightComputer<f32, MAX_PHASES>>),
    /// Over a link, with the telemetry of its last answer.
    Remote(Box<dyn RemoteComputer>, Box<Telemetry<f64>>),
}

impl Onboard {
    /// Builds the flight computer of `precision` from the `f64` configuration.
    pub(crate) fn new(
        precision: Precision,
        config: &Config<f64, MAX_PHASES>,
    ) -> Result<Self, dfmav_control::ConfigError> {
        Ok(match precision {
            Precision::F64 => Self::F64(Box::new(FlightComputer::new(*config)?)),
            Precision::F32 => Self::F32(Box::new(FlightComputer::new(config_as::<f32>(config))?)),
        })
    }

    /// The periodic tick (`interrupt` false) or the contact-sensor interrupt.
    pub(crate) fn evaluate(
        &mut self,
        frame: &SensorFrame<f64>,
        interrupt: bool,
    ) -> Result<Input<f64>, LinkFailure> {
        Ok(match (self, interrupt) {
            (Self::F64(computer), false) => computer.tick(frame),
            (Self::F64(computer), true) => computer.interrupt(frame),
            (Self::F32(computer), false) => widen_command(computer.tick(&narrow_frame(frame))),
            (Self::F32(computer), true) => widen_command(computer.interrupt(&narrow_frame(frame))),
            (Self::Remote(remote, last), _) => {
                **last = remote.evaluate(frame, interrupt)?;
                last.command
            }
        })
    }

    /// The last evaluation's telemetry, in `f64` (exact).
    pub(crate) fn telemetry(&self) -> Telemetry<f64> {
        match self {
            Self::F64(computer) => *computer.telemetry(),
            Self::F32(computer) => widen_telemetry(computer.telemetry()),
            Self::Remote(_, last) => **last,
        }
    }

    /// Every fault raised so far.
    pub(crate) fn faults(&self) -> FaultFlags {
        match self {
            Self::F64(computer) => computer.supervisor().faults(),
            Self::F32(computer) => computer.supervisor().faults(),
            Self::Remote(_, last) => last.faults,
        }
    }

    /// The link, if the flight computer is at the other end of one.
    pub(crate) fn remote(&mut self) -> Option<&mut dyn RemoteComputer> {
        match self {
            Self::Remote(remote, _) => Some(remote.as_mut()),
            Self::F64(_) | Self::F32(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f64_configuration_is_unchanged() {
        let config = Config::standard(dfmav_control::PAPER_PLAN_F64, 1_000_000);
        let mut plan: Plan<f64, MAX_PHASES> = Plan::new();
        for phase in config.plan.phases() {
            plan.try_push(*phase).unwrap();
        }
        plan.start = config.plan.start;
        plan.recovery = config.plan.recovery;
        plan.safe_free_flight = config.plan.safe_free_flight;
        plan.safe_contact = config.plan.safe_contact;
        plan.docked = config.plan.docked;
        plan.min_dwell_nanos = config.plan.min_dwell_nanos;
        plan.max_rebounds = config.plan.max_rebounds;
        let config = Config {
            plan,
            ..Config::standard(Plan::new(), 1_000_000)
        };
        let same: Config<f64, MAX_PHASES> = config_as(&config);
        assert_eq!(same.plan, config.plan);
        assert_eq!(same.params, config.params);
        let single: Config<f32, MAX_PHASES> = config_as(&config);
        assert_eq!(single.plan.len(), config.plan.len());
        assert_eq!(single.params.mass, config.params.mass as f32);
        assert_eq!(single.validate(), Ok(()));
    }
}
