//! The bench feed: recorded sensor frames in, commands and tick costs out.
//!
//! This is a measurement format, not the flight protocol (that is the HIL link's). Both files
//! are little-endian; the host side (`examples/firmware_feed.rs`) includes this very module, so
//! the two ends cannot disagree.
//!
//! Feed file (host -> firmware): a [`FEED_HEADER`]-byte header, `FEED_MAGIC`, the tick period
//! (`i64`, ns), the frame count (`u32`) and the estimator's fix schedule (`u16` ticks between
//! fixes, `u16` ticks of latency; both 0 for a computer without the estimator); then `count`
//! frames of [`FRAME_BYTES`] bytes: `time_nanos` `i64`, `x xdot z zdot theta thetadot` as `f32`,
//! the contact flag `u8` (0 or 1), the parts present `u8` (bit 0 the IMU sample, bit 1 the fix)
//! and 2 zero bytes, the impact counter `u32`; the IMU's `gyro accel_x accel_z` as `f32` and 4
//! zero bytes; the fix's `taken_nanos` `i64` and `x z theta` as `f32`, 4 zero bytes.
//!
//! Result file (firmware -> host): one [`RECORD_BYTES`]-byte record per tick, the command's
//! `thrust` and `flap` bit patterns (`u32` each) and the tick's SysTick counts (`u32`); then a
//! [`TRAILER_BYTES`]-byte trailer: `RESULT_MAGIC`, the ticks run (`u32`), the deepest stack of
//! any tick and of `FlightComputer::new`, and the whole program's deepest stack below the top of
//! RAM (bytes, `u32` each).

use dfmav_control::{ActuatorCommand, ImuSample, PositionFix, SensorFrame};
use dfmav_model::State;

/// First 8 bytes of a feed file.
pub const FEED_MAGIC: [u8; 8] = *b"DFMAVFD2";
/// First 8 bytes of a result trailer.
pub const RESULT_MAGIC: [u8; 8] = *b"DFMAVRS1";
/// Feed header size, bytes.
pub const FEED_HEADER: usize = 24;
/// One frame, bytes.
pub const FRAME_BYTES: usize = 80;
/// One result record, bytes.
pub const RECORD_BYTES: usize = 12;
/// The result trailer, bytes.
pub const TRAILER_BYTES: usize = 24;

/// A feed file's header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeedHeader {
    /// The tick period, ns.
    pub period_nanos: i64,
    /// Frames that follow.
    pub count: u32,
    /// The estimator's `(fix_every, fix_latency)`, ticks; `None` without one.
    pub estimator: Option<(u16, u16)>,
}

/// The result file's trailer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Trailer {
    /// Ticks run.
    pub ticks: u32,
    /// Deepest stack below the caller of any tick, bytes.
    pub stack_tick: u32,
    /// Deepest stack below the caller of `FlightComputer::new`, bytes.
    pub stack_new: u32,
    /// Deepest stack of the whole program, from the top of RAM, bytes.
    pub stack_total: u32,
}

/// One tick's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    /// The command sent.
    pub command: ActuatorCommand<f32>,
    /// SysTick counts the tick took.
    pub counts: u32,
}

fn word(bytes: &[u8], at: usize) -> Option<u32> {
    let slice = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(slice.try_into().ok()?))
}

fn long(bytes: &[u8], at: usize) -> Option<i64> {
    let slice = bytes.get(at..at.checked_add(8)?)?;
    Some(i64::from_le_bytes(slice.try_into().ok()?))
}

fn put(bytes: &mut [u8], at: usize, value: &[u8]) -> Option<()> {
    bytes
        .get_mut(at..at.checked_add(value.len())?)?
        .copy_from_slice(value);
    Some(())
}

impl FeedHeader {
    /// Decodes a header; `None` for a wrong magic or length.
    #[must_use]
    pub fn decode(bytes: &[u8]) -> Option<Self> {
        (bytes.len() == FEED_HEADER && bytes.get(..8)? == FEED_MAGIC).then_some(())?;
        let schedule = word(bytes, 20)?;
        let (every, latency) = ((schedule & 0xffff) as u16, (schedule >> 16) as u16);
        Some(Self {
            period_nanos: long(bytes, 8)?,
            count: word(bytes, 16)?,
            estimator: (every > 0).then_some((every, latency)),
        })
    }

    /// Encodes into `bytes` (at least [`FEED_HEADER`] long).
    pub fn encode(&self, bytes: &mut [u8]) -> Option<()> {
        put(bytes, 0, &FEED_MAGIC)?;
        put(bytes, 8, &self.period_nanos.to_le_bytes())?;
        put(bytes, 16, &self.count.to_le_bytes())?;
        let (every, latency) = self.estimator.unwrap_or((0, 0));
        put(bytes, 20, &every.to_le_bytes())?;
        put(bytes, 22, &latency.to_le_bytes())
    }
}

/// Decodes one frame; `None` for a wrong length or a contact flag other than 0 or 1.
#[must_use]
pub fn decode_frame(bytes: &[u8]) -> Option<SensorFrame<f32>> {
    (bytes.len() == FRAME_BYTES).then_some(())?;
    let real = |at: usize| word(bytes, at).map(f32::from_bits);
    let contact = match bytes.get(32)? {
        0 => false,
        1 => true,
        _ => return None,
    };
    let parts = *bytes.get(33)?;
    if parts & !0b11 != 0 {
        return None;
    }
    let imu = if parts & 1 != 0 {
        Some(ImuSample {
            gyro: real(40)?,
            accel_x: real(44)?,
            accel_z: real(48)?,
        })
    } else {
        None
    };
    let fix = if parts & 2 != 0 {
        Some(PositionFix {
            taken_nanos: long(bytes, 56)?,
            x: real(64)?,
            z: real(68)?,
            theta: real(72)?,
        })
    } else {
        None
    };
    Some(SensorFrame {
        time_nanos: long(bytes, 0)?,
        state: State {
            x: real(8)?,
            xdot: real(12)?,
            z: real(16)?,
            zdot: real(20)?,
            theta: real(24)?,
            thetadot: real(28)?,
        },
        contact,
        impact_count: word(bytes, 36)?,
        imu,
        fix,
    })
}

/// Encodes one frame into `bytes` (at least [`FRAME_BYTES`] long).
pub fn encode_frame(frame: &SensorFrame<f32>, bytes: &mut [u8]) -> Option<()> {
    let s = &frame.state;
    put(bytes, 0, &frame.time_nanos.to_le_bytes())?;
    for (index, value) in [s.x, s.xdot, s.z, s.zdot, s.theta, s.thetadot]
        .into_iter()
        .enumerate()
    {
        put(bytes, 8 + 4 * index, &value.to_bits().to_le_bytes())?;
    }
    let parts = u8::from(frame.imu.is_some()) | (u8::from(frame.fix.is_some()) << 1);
    put(bytes, 32, &[u8::from(frame.contact), parts, 0, 0])?;
    put(bytes, 36, &frame.impact_count.to_le_bytes())?;
    let imu = frame.imu.unwrap_or_default();
    for (index, value) in [imu.gyro, imu.accel_x, imu.accel_z, 0.0]
        .into_iter()
        .enumerate()
    {
        put(bytes, 40 + 4 * index, &value.to_bits().to_le_bytes())?;
    }
    let fix = frame.fix.unwrap_or_default();
    put(bytes, 56, &fix.taken_nanos.to_le_bytes())?;
    for (index, value) in [fix.x, fix.z, fix.theta, 0.0].into_iter().enumerate() {
        put(bytes, 64 + 4 * index, &value.to_bits().to_le_bytes())?;
    }
    Some(())
}

impl Record {
    /// Encodes into `bytes` (at least [`RECORD_BYTES`] long).
    pub fn encode(&self, bytes: &mut [u8]) -> Option<()> {
        put(bytes, 0, &self.command.thrust.to_bits().to_le_bytes())?;
        put(bytes, 4, &self.command.flap.to_bits().to_le_bytes())?;
        put(bytes, 8, &self.counts.to_le_bytes())
    }

    /// Decodes one record; `None` for a wrong length.
    #[must_use]
    pub fn decode(bytes: &[u8]) -> Option<Self> {
        (bytes.len() == RECORD_BYTES).then_some(())?;
        Some(Self {
            command: ActuatorCommand {
                thrust: f32::from_bits(word(bytes, 0)?),
                flap: f32::from_bits(word(bytes, 4)?),
            },
            counts: word(bytes, 8)?,
        })
    }
}

impl Trailer {
    /// Encodes into `bytes` (at least [`TRAILER_BYTES`] long).
    pub fn encode(&self, bytes: &mut [u8]) -> Option<()> {
        put(bytes, 0, &RESULT_MAGIC)?;
        put(bytes, 8, &self.ticks.to_le_bytes())?;
        put(bytes, 12, &self.stack_tick.to_le_bytes())?;
        put(bytes, 16, &self.stack_new.to_le_bytes())?;
        put(bytes, 20, &self.stack_total.to_le_bytes())
    }

    /// Decodes a trailer; `None` for a wrong magic or length.
    #[must_use]
    pub fn decode(bytes: &[u8]) -> Option<Self> {
        (bytes.len() == TRAILER_BYTES && bytes.get(..8)? == RESULT_MAGIC).then_some(())?;
        Some(Self {
            ticks: word(bytes, 8)?,
            stack_tick: word(bytes, 12)?,
            stack_new: word(bytes, 16)?,
            stack_total: word(bytes, 20)?,
        })
    }
}
