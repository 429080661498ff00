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
    EstimateReport, EstimatorTelemetry, ImuSample, PositionFix, Precision, SensorFrame, Telemetry,
};
use dfmav_model::{ContactState, Input, Real, State, TimeLawSample};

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
        state: s.map(T::lit),
        contact: frame.contact,
        impact_count: frame.impact_count,
        imu: frame.imu.map(|imu| ImuSample {
            gyro: T::lit(imu.gyro),
            accel_x: T::lit(imu.accel_x),
            accel_z: T::lit(imu.accel_z),
        }),
        fix: frame.fix.map(|fix| PositionFix {
            taken_nanos: fix.taken_nanos,
            x: T::lit(fix.x),
            z: T::lit(fix.z),
            theta: T::lit(fix.theta),
        }),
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
    s.map(Real::to_f64)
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

/// An estimate report of precision `T` in `f64` (exact).
#[must_use]
pub fn widen_estimate<T: Real>(e: &EstimateReport<T>) -> EstimateReport<f64> {
    let t = &e.estimator;
    EstimateReport {
        state: widen_state(e.state),
        status: e.status,
        wall: e.wall.to_f64(),
        estimator: EstimatorTelemetry {
            biases: t.biases.map(Real::to_f64),
            variances: t.variances.map(Real::to_f64),
            innovations: t.innovations.map(Real::to_f64),
            rejected: t.rejected,
            fused: t.fused,
            rejections: t.rejections,
            skipped: t.skipped,
        },
    }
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
            imu: None,
            fix: None,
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
