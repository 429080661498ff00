//! The float precision of the flight computer, and the only conversions between it and the
//! simulator's `f64`.
//!
//! The simulator works in `f64`. A flight computer of precision `T` sees sensor frames narrowed
//! to `T` ([`narrow_frame`]: every state component rounded to nearest, `f64 as f32`; time,
//! contact flag and impact count unchanged) and its command is widened back to `f64`
//! ([`widen_command`], exact). For `T = f64` both are the identity, bit for bit. The
//! in-process simulation and the link make the same two conversions at the same two places
//! (before the tick or interrupt, after it), which is what makes a link run bit-identical to
//! the in-process run of the same precision.

use dfmav_control::{
    Config, ContactGains, FreeFlightGains, MeasurementLimits, Phase, Plan, Primitive, SensorFrame,
    Shape, Source, Telemetry, Trigger,
};
use dfmav_model::{ContactState, Input, Params, Real, State, TimeLawSample};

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

/// A float that goes on the wire: its [`Precision`] and its little-endian IEEE 754 bytes.
pub trait WireReal: Real {
    /// The precision of this type.
    const PRECISION: Precision;
    /// Bytes on the wire (8 for `f64`, 4 for `f32`).
    const SIZE: usize;
    /// Writes the little-endian bytes into `out[..SIZE]`; `None` if `out` is shorter.
    fn write_le(self, out: &mut [u8]) -> Option<()>;
    /// Reads a value from `bytes[..SIZE]`, bit-exact (NaN payloads kept); `None` if `bytes`
    /// is shorter.
    fn read_le(bytes: &[u8]) -> Option<Self>;
}

impl WireReal for f64 {
    const PRECISION: Precision = Precision::F64;
    const SIZE: usize = 8;
    fn write_le(self, out: &mut [u8]) -> Option<()> {
        out.get_mut(..8)?.copy_from_slice(&self.to_le_bytes());
        Some(())
    }
    fn read_le(bytes: &[u8]) -> Option<Self> {
        let array: [u8; 8] = bytes.get(..8)?.try_into().ok()?;
        Some(Self::from_le_bytes(array))
    }
}

impl WireReal for f32 {
    const PRECISION: Precision = Precision::F32;
    const SIZE: usize = 4;
    fn write_le(self, out: &mut [u8]) -> Option<()> {
        out.get_mut(..4)?.copy_from_slice(&self.to_le_bytes());
        Some(())
    }
    fn read_le(bytes: &[u8]) -> Option<Self> {
        let array: [u8; 4] = bytes.get(..4)?.try_into().ok()?;
        Some(Self::from_le_bytes(array))
    }
}

/// The simulator's `f64` sensor frame as a flight computer of precision `T` sees it: every
/// state component rounded to nearest ([`Real::lit`]); the time, the contact flag and the
/// impact count unchanged.
#[must_use]
pub fn narrow_frame<T: Real>(frame: &SensorFrame<f64>) -> SensorFrame<T> {
    let s = &frame.state;
    SensorFrame {
        time_nanos: frame.time_nanos,
        state: State {
            x: T::lit(s.x),
            xdot: T::lit(s.xdot),
            z: T::lit(s.z),
            zdot: T::lit(s.zdot),
            theta: T::lit(s.theta),
            thetadot: T::lit(s.thetadot),
        },
        contact: frame.contact,
        impact_count: frame.impact_count,
    }
}

/// A command of precision `T` in the simulator's `f64` (exact).
#[must_use]
pub fn widen_command<T: Real>(command: Input<T>) -> Input<f64> {
    Input {
        thrust: command.thrust.to_f64(),
        flap: command.flap.to_f64(),
    }
}

fn widen_state<T: Real>(s: State<T>) -> State<f64> {
    State {
        x: s.x.to_f64(),
        xdot: s.xdot.to_f64(),
        z: s.z.to_f64(),
        zdot: s.zdot.to_f64(),
        theta: s.theta.to_f64(),
        thetadot: s.thetadot.to_f64(),
    }
}

fn widen_contact<T: Real>(s: ContactState<T>) -> ContactState<f64> {
    ContactState {
        theta: s.theta.to_f64(),
        thetadot: s.thetadot.to_f64(),
        beta: s.beta.to_f64(),
        betadot: s.betadot.to_f64(),
    }
}

/// A telemetry record of precision `T` in `f64` (exact), for the simulator's loggers.
#[must_use]
pub fn widen_telemetry<T: Real>(t: &Telemetry<T>) -> Telemetry<f64> {
    Telemetry {
        time_nanos: t.time_nanos,
        ticks: t.ticks,
        interrupt: t.interrupt,
        mode: t.mode,
        phase: t.phase,
        phase_entered_nanos: t.phase_entered_nanos,
        law: TimeLawSample {
            value: t.law.value.to_f64(),
            rate: t.law.rate.to_f64(),
            accel: t.law.accel.to_f64(),
            jerk: t.law.jerk.to_f64(),
            snap: t.law.snap.to_f64(),
        },
        reference: widen_state(t.reference),
        contact_reference: widen_contact(t.contact_reference),
        reference_input: widen_command(t.reference_input),
        error: widen_state(t.error),
        contact_error: widen_contact(t.contact_error),
        command: widen_command(t.command),
        lateral_force: t.lateral_force.to_f64(),
        safe_command: t.safe_command,
        faults: t.faults,
        new_fault: t.new_fault,
        impacts: t.impacts,
        rebound: t.rebound,
        transitions: t.transitions,
        entered: t.entered,
    }
}

/// `config` in precision `T`: every real rounded to nearest ([`Real::lit`]; the identity for
/// `f64`), every integer (times, phase ids, counts) unchanged. The plan is rebuilt phase by
/// phase; the flight computer validates the result again.
///
/// This is how the simulator builds an `f32` flight computer from a scenario, and how firmware
/// should build its configuration so that the handshake's hashes match: from the `f64`
/// values, rounded once. A configuration computed in `f32` (`Params::<f32>::paper()` derives
/// `impact_window` in `f32`) can differ in the last bit and is refused.
///
/// # Example
/// ```
/// use dfmav_control::{Config, PAPER_PLAN_F64};
/// let firmware: Config<f32, 12> = dfmav_link::config_as(&Config::standard(PAPER_PLAN_F64, 1_000_000));
/// assert_eq!(firmware.validate(), Ok(()));
/// ```
#[must_use]
pub fn config_as<T: Real, const N: usize>(config: &Config<f64, N>) -> Config<T, N> {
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

fn plan_as<T: Real, const N: usize>(plan: &Plan<f64, N>) -> Plan<T, N> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f64_conversions_are_the_identity_bit_for_bit() {
        let frame = SensorFrame {
            time_nanos: 17,
            state: State {
                x: 0.1,
                xdot: -1e-300,
                z: 2.8,
                zdot: f64::MIN_POSITIVE,
                theta: -0.0,
                thetadot: 1.0 / 3.0,
            },
            contact: true,
            impact_count: 3,
        };
        let narrowed: SensorFrame<f64> = narrow_frame(&frame);
        assert_eq!(narrowed.state.xdot.to_bits(), frame.state.xdot.to_bits());
        assert_eq!(narrowed.state.theta.to_bits(), (-0.0_f64).to_bits());
        assert_eq!(narrowed, frame);
        let f32_frame: SensorFrame<f32> = narrow_frame(&frame);
        assert_eq!(f32_frame.state.thetadot, (1.0_f64 / 3.0) as f32);
        assert_eq!(f32_frame.impact_count, 3);
    }

    #[test]
    fn wire_bytes_round_trip_bit_exact() {
        let mut buffer = [0_u8; 8];
        for value in [0.1_f64, -0.0, f64::NAN, f64::INFINITY, 1e-310] {
            value.write_le(&mut buffer).unwrap();
            assert_eq!(f64::read_le(&buffer).unwrap().to_bits(), value.to_bits());
        }
        let value = f32::from_bits(0x7FC0_1234);
        value.write_le(&mut buffer).unwrap();
        assert_eq!(f32::read_le(&buffer).unwrap().to_bits(), 0x7FC0_1234);
        assert_eq!(f32::read_le(&buffer[..3]), None);
        assert_eq!(1.0_f64.write_le(&mut buffer[..7]), None);
    }
}
