//! The frames and their byte layouts (`docs/hil.md` has the tables).
//!
//! Every frame is `MAGIC, VERSION, kind, precision`, a payload fixed by the kind and the
//! precision, and a CRC-32 (ISO-HDLC, the zlib/Ethernet one) of everything before it, all
//! little-endian. On the wire a frame is COBS-stuffed and ends with a `0x00` delimiter
//! ([`crate::encode`], [`crate::FrameReader`]).

use dfmav_control::{
    EstimateReport, EstimateStatus, EstimatorTelemetry, FaultFlags, FaultKind, ImuSample, Mode,
    PositionFix, SensorFrame, Telemetry,
};
use dfmav_model::{ContactState, Input, State, TimeLawSample};

use crate::error::DecodeError;
use crate::sign::{LinkKey, SIGNATURE_LEN, SIGNED, Signature};
use crate::upload::{RECORD_MAX, Text};
use crate::wire::{Reader, Writer};
use crate::{Precision, WireReal};

mod read;

use read::{
    check_crc, read_actuator, read_hello, read_param, read_param_reply, read_reply, read_sensor,
    read_upload, read_upload_ack, verify,
};

/// First byte of every frame.
pub const MAGIC: u8 = 0xDF;
/// The protocol version this crate speaks. Both sides must speak the same one.
pub const VERSION: u8 = 4;

/// Phase changes an actuator frame reports ([`Telemetry::entered`]).
pub const ENTERED_LEN: usize = dfmav_control::supervisor::MAX_TRANSITIONS_PER_TICK;

const HEADER_LEN: usize = 4;
const CRC_LEN: usize = 4;

/// The kind byte of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Simulator -> flight computer: start a session ([`Hello`]).
    Hello = 1,
    /// Flight computer -> simulator: the handshake's answer ([`HelloReply`]).
    HelloReply = 2,
    /// Simulator -> flight computer: evaluate ([`SensorMessage`]).
    Sensor = 3,
    /// Flight computer -> simulator: the command ([`ActuatorMessage`]).
    Actuator = 4,
    /// Simulator -> flight computer: the run is over.
    Bye = 5,
    /// Simulator -> flight computer: one record of a configuration ([`UploadMessage`]).
    Upload = 6,
    /// Flight computer -> simulator: a record's answer ([`UploadAck`]).
    UploadAck = 7,
    /// A parameter client -> flight computer: list, get or set one parameter
    /// ([`ParamRequest`]).
    Param = 8,
    /// Flight computer -> parameter client: its answer ([`ParamReply`]).
    ParamReply = 9,
}

impl Kind {
    const fn from_byte(byte: u8) -> Option<Self> {
        match byte {
            1 => Some(Self::Hello),
            2 => Some(Self::HelloReply),
            3 => Some(Self::Sensor),
            4 => Some(Self::Actuator),
            5 => Some(Self::Bye),
            6 => Some(Self::Upload),
            7 => Some(Self::UploadAck),
            8 => Some(Self::Param),
            9 => Some(Self::ParamReply),
            _ => None,
        }
    }
}

/// The precision byte of the header: 0 for `f64`, 1 for `f32`.
const fn precision_byte(precision: Precision) -> u8 {
    match precision {
        Precision::F64 => 0,
        Precision::F32 => 1,
    }
}

/// The precision of a header byte.
const fn precision_of_byte(byte: u8) -> Option<Precision> {
    match byte {
        0 => Some(Precision::F64),
        1 => Some(Precision::F32),
        _ => None,
    }
}

/// The handshake's request: what the simulator expects of the flight computer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Hello {
    /// The precision the flight computer must run (the header's precision byte).
    pub precision: Precision,
    /// A number the simulator picks per run: a repeated `Hello` of the same session is
    /// answered again without resetting the flight computer; a new one resets it.
    pub session: u32,
    /// The tick period, ns.
    pub period_nanos: i64,
    /// [`crate::plan_hash`] of the plan in `precision`.
    pub plan_hash: u64,
    /// [`crate::parameter_hash`] of the rest of the configuration in `precision`.
    pub parameter_hash: u64,
    /// Ask for the full telemetry in every actuator frame (for logs identical to an
    /// in-process run); without it, only the command, mode, phase and faults come back.
    pub telemetry: bool,
}

/// Why the flight computer refused a session.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Refusal {
    /// Another protocol version (the reply's header carries the flight computer's).
    Version,
    /// The flight computer runs another precision.
    Precision,
    /// Another tick period.
    Period,
    /// Another plan.
    Plan,
    /// Other parameters, gains or limits.
    Parameters,
    /// One side signs the link and the other does not ([`crate::LinkKey`]).
    Authentication,
}

impl Refusal {
    const fn code(self) -> u8 {
        match self {
            Self::Version => 1,
            Self::Precision => 2,
            Self::Period => 3,
            Self::Plan => 4,
            Self::Parameters => 5,
            Self::Authentication => 6,
        }
    }

    const fn from_code(code: u8) -> Option<Option<Self>> {
        match code {
            0 => Some(None),
            1 => Some(Some(Self::Version)),
            2 => Some(Some(Self::Precision)),
            3 => Some(Some(Self::Period)),
            4 => Some(Some(Self::Plan)),
            5 => Some(Some(Self::Parameters)),
            6 => Some(Some(Self::Authentication)),
            _ => None,
        }
    }

    /// What differs, in words.
    #[must_use]
    pub const fn describe(self) -> &'static str {
        match self {
            Self::Version => "protocol version",
            Self::Precision => "controller precision",
            Self::Period => "tick period",
            Self::Plan => "plan",
            Self::Parameters => "parameters, gains or limits",
            Self::Authentication => "link key",
        }
    }
}

/// The handshake's answer: the flight computer's own configuration, and whether it accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HelloReply {
    /// The flight computer's precision (the header's precision byte).
    pub precision: Precision,
    /// `None`: accepted, sensor frames may follow. `Some`: refused, and why.
    pub refusal: Option<Refusal>,
    /// The session of the `Hello` answered.
    pub session: u32,
    /// The flight computer's tick period, ns.
    pub period_nanos: i64,
    /// The flight computer's plan hash.
    pub plan_hash: u64,
    /// The flight computer's parameter hash.
    pub parameter_hash: u64,
}

/// One evaluation request: a tick, or the off-grid contact-sensor interrupt (SPEC 7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorMessage<T> {
    /// The session of the accepted [`Hello`]: the flight computer drops a sensor frame of any
    /// other session.
    pub session: u32,
    /// Frame counter: 0 for the first of a session, +1 (wrapping) for each new request, the
    /// same for a retry.
    pub counter: u32,
    /// `true`: [`dfmav_control::FlightComputer::interrupt`]; `false`: `tick`.
    pub interrupt: bool,
    /// What the sensors report.
    pub frame: SensorFrame<T>,
}

/// The answer to a [`SensorMessage`]: the flight computer's telemetry after the evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorMessage<T> {
    /// The session of the sensor frame answered: the simulator drops an answer of any other.
    pub session: u32,
    /// The counter of the sensor frame answered.
    pub counter: u32,
    /// `true` when every telemetry field is on the wire; `false` when only the command
    /// (`u_M`, `u_F`), mode, phase, faults, the new fault, the phases entered and the flags
    /// are, the rest being default.
    pub full: bool,
    /// The telemetry ([`Telemetry::command`] is the command).
    pub telemetry: Telemetry<T>,
    /// The computer's estimate and its estimator's report, in a full frame of a computer that
    /// estimates its state (`[sensors] kind = "imu"`); `None` otherwise.
    pub estimate: Option<EstimateReport<T>>,
}

/// Which frames a reader decodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Reading {
    /// Every kind.
    Any,
    /// What a simulator sends a flight computer (`Hello`, sensor, `Bye`, upload, parameter
    /// requests).
    ToComputer,
}

/// One record of a configuration upload ([`crate::upload`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UploadMessage {
    /// The uploading simulator's session (of the `Hello` the flight computer refused).
    pub session: u32,
    /// The record's index: 0 starts an upload (and abandons one in progress).
    pub index: u8,
    /// How many records the upload has ([`crate::upload::record_count`]).
    pub count: u8,
    /// The record's length.
    pub len: u8,
    /// The record, in its first `len` bytes.
    pub body: [u8; RECORD_MAX],
}

impl UploadMessage {
    /// The record's bytes.
    #[must_use]
    pub fn record(&self) -> &[u8] {
        self.body.get(..usize::from(self.len)).unwrap_or_default()
    }
}

/// What became of an upload's record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UploadStatus {
    /// Read; the next may follow.
    Stored,
    /// The last record: the whole configuration was validated and is the one flown now (the
    /// answer carries its hashes).
    Accepted,
    /// Not read, or refused by validation: the answer's text names the field; the previous
    /// configuration stays.
    Refused,
    /// A flight session is open: nothing is changed during a flight.
    Busy,
    /// Not the record expected next (the text says which is); nothing changed.
    OutOfOrder,
}

impl UploadStatus {
    const fn code(self) -> u8 {
        match self {
            Self::Stored => 0,
            Self::Accepted => 1,
            Self::Refused => 2,
            Self::Busy => 3,
            Self::OutOfOrder => 4,
        }
    }

    const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Stored),
            1 => Some(Self::Accepted),
            2 => Some(Self::Refused),
            3 => Some(Self::Busy),
            4 => Some(Self::OutOfOrder),
            _ => None,
        }
    }
}

/// The flight computer's answer to an [`UploadMessage`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UploadAck {
    /// The session of the record answered.
    pub session: u32,
    /// Its index.
    pub index: u8,
    /// What became of it.
    pub status: UploadStatus,
    /// The plan hash of the configuration flown now (the new one after `Accepted`).
    pub plan_hash: u64,
    /// Its parameter hash.
    pub parameter_hash: u64,
    /// Why, for `Refused`, `Busy` and `OutOfOrder` (empty otherwise).
    pub text: Text,
}

/// What a [`ParamRequest`] asks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamOp {
    /// The parameter of index `index` (a list asks for 0, 1, ... until `Unknown`).
    Get,
    /// The parameter named `name`.
    Find,
    /// Set the parameter named `name` to `value`.
    Set,
}

/// A request of the parameter protocol ([`crate::param`]): answered only while no flight
/// session is open.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamRequest<T> {
    /// The client's session id (echoed; not a flight session).
    pub session: u32,
    /// What it asks.
    pub op: ParamOp,
    /// The index asked for ([`ParamOp::Get`]).
    pub index: u8,
    /// The new value ([`ParamOp::Set`]).
    pub value: T,
    /// The name ([`ParamOp::Find`], [`ParamOp::Set`]): `params.mass`, `limits.speed`.
    pub name: Text,
}

/// What became of a [`ParamRequest`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamStatus {
    /// The parameter, as it is (for a set: the new value, and the hash changed).
    Value,
    /// No parameter of that index or name (the end of a list).
    Unknown,
    /// The value is refused by the configuration's validation (the text says why); nothing
    /// changed.
    Refused,
    /// A flight session (or an upload) is in progress: nothing is changed or read during a
    /// flight.
    Busy,
}

impl ParamStatus {
    const fn code(self) -> u8 {
        match self {
            Self::Value => 0,
            Self::Unknown => 1,
            Self::Refused => 2,
            Self::Busy => 3,
        }
    }

    const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Value),
            1 => Some(Self::Unknown),
            2 => Some(Self::Refused),
            3 => Some(Self::Busy),
            _ => None,
        }
    }
}

/// The flight computer's answer to a [`ParamRequest`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamReply<T> {
    /// The request's session.
    pub session: u32,
    /// What became of it.
    pub status: ParamStatus,
    /// The parameter's index.
    pub index: u8,
    /// How many parameters the flight computer has.
    pub count: u8,
    /// Its value (0 unless `Value`).
    pub value: T,
    /// The parameter hash of the configuration flown now (after a set, the new one).
    pub parameter_hash: u64,
    /// The parameter's name for `Value`, why for `Refused` and `Busy`.
    pub text: Text,
}

/// Any frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Frame<T> {
    /// [`Hello`].
    Hello(Hello),
    /// [`HelloReply`].
    HelloReply(HelloReply),
    /// [`SensorMessage`].
    Sensor(SensorMessage<T>),
    /// [`ActuatorMessage`].
    Actuator(ActuatorMessage<T>),
    /// The run is over: ends the session of this id (a `Bye` of any other is dropped).
    Bye {
        /// The session ended.
        session: u32,
    },
    /// [`UploadMessage`].
    Upload(UploadMessage),
    /// [`ParamRequest`].
    Param(ParamRequest<T>),
    /// [`ParamReply`].
    ParamReply(ParamReply<T>),
    /// [`UploadAck`].
    UploadAck(UploadAck),
}

const HELLO_PAYLOAD: usize = 4 + 8 + 8 + 8 + 1;
const REPLY_PAYLOAD: usize = 1 + 4 + 8 + 8 + 8;
const SENSOR_FIXED: usize = 4 + 4 + 1 + 8 + 4;
/// An IMU sample: gyro, accelerometer `x`, `z`.
const IMU_REALS: usize = 3;
/// A fix: when it was taken (i64), then `x`, `z`, `theta`.
const FIX_FIXED: usize = 8;
const FIX_REALS: usize = 3;
/// An estimate report: status, rejected, fused, rejections, skipped; then the state (6), the
/// wall, the biases (3), the variances (9), the innovations (3).
const ESTIMATE_FIXED: usize = 1 + 1 + 4 + 4 + 4;
const ESTIMATE_REALS: usize = 6 + 1 + 3 + 9 + 3;
const SENSOR_FLAGS_AT: usize = HEADER_LEN + 4 + 4;
const ACTUATOR_FIXED: usize = 4 + 4 + 1 + 1 + 1 + 1 + ENTERED_LEN + 2 + 1;
const BYE_PAYLOAD: usize = 4;
/// An upload record: session, index, count, length, then the record.
const UPLOAD_FIXED: usize = 4 + 1 + 1 + 1;
/// An upload's answer: session, index, status, text length, the two hashes, then the text.
const UPLOAD_ACK_FIXED: usize = 4 + 1 + 1 + 1 + 8 + 8;
/// A parameter request: session, op, index, name length; then the value and the name.
const PARAM_FIXED: usize = 4 + 1 + 1 + 1;
/// Its answer: session, status, index, text length, count, the parameter hash; then the value
/// and the text.
const PARAM_REPLY_FIXED: usize = 4 + 1 + 1 + 1 + 1 + 8;
/// Where the length byte of an upload or parameter frame, or of their answers, is.
const UPLOAD_LEN_AT: usize = HEADER_LEN + 4 + 1 + 1;
/// Where an actuator frame's flags byte is: after the header, the session and the counter.
const ACTUATOR_FLAGS_AT: usize = HEADER_LEN + 4 + 4;
const TELEMETRY_FIXED: usize = 8 + 8 + 8 + 4;
/// Reals of the full telemetry block: law 5, reference 6, contact reference 4, reference
/// input 2, error 6, contact error 4, lateral force 1.
const TELEMETRY_REALS: usize = 28;

/// Bytes of a frame of `kind` with floats of `size` bytes (`full`: actuator telemetry).
/// A frame's length from its kind, float size and flags byte (the sensor's or the actuator's:
/// what optional parts it carries).
const fn frame_len(kind: Kind, size: usize, flags: u8) -> usize {
    HEADER_LEN
        + CRC_LEN
        + match kind {
            Kind::Hello => HELLO_PAYLOAD,
            Kind::HelloReply => REPLY_PAYLOAD,
            Kind::Sensor => {
                SENSOR_FIXED
                    + 6 * size
                    + if flags & SENSOR_IMU != 0 {
                        IMU_REALS * size
                    } else {
                        0
                    }
                    + if flags & SENSOR_FIX != 0 {
                        FIX_FIXED + FIX_REALS * size
                    } else {
                        0
                    }
            }
            Kind::Actuator => {
                ACTUATOR_FIXED
                    + 2 * size
                    + if flags & ACT_FULL != 0 {
                        TELEMETRY_FIXED + TELEMETRY_REALS * size
                    } else {
                        0
                    }
                    + if flags & ACT_ESTIMATE != 0 {
                        ESTIMATE_FIXED + ESTIMATE_REALS * size
                    } else {
                        0
                    }
            }
            Kind::Bye => BYE_PAYLOAD,
            // `flags` is the length byte there.
            Kind::Upload => UPLOAD_FIXED + flags as usize,
            Kind::UploadAck => UPLOAD_ACK_FIXED + flags as usize,
            Kind::Param => PARAM_FIXED + size + flags as usize,
            Kind::ParamReply => PARAM_REPLY_FIXED + size + flags as usize,
        }
}

/// The longest frame before COBS: a signed full actuator frame in `f64` (311 bytes).
pub const MAX_FRAME_LEN: usize =
    frame_len(Kind::Actuator, 8, ACT_FULL | ACT_ESTIMATE) + SIGNATURE_LEN;
/// The longest frame on the wire: COBS adds at most one byte per 254 and one more, then the
/// delimiter.
pub const MAX_WIRE_LEN: usize = MAX_FRAME_LEN + MAX_FRAME_LEN / 254 + 2;

/// Bytes of an unsigned frame before COBS, for the documentation and buffer sizes (a signed
/// one has [`SIGNATURE_LEN`] more).
#[must_use]
pub const fn frame_size(kind: Kind, precision: Precision, full: bool) -> usize {
    frame_len(
        kind,
        precision.float_size(),
        if full { ACT_FULL } else { 0 },
    )
}

/// The length of a sensor frame with an IMU sample and a fix or without ([`frame_size`] is
/// that of one with neither).
#[must_use]
pub const fn sensor_frame_size(precision: Precision, imu: bool, fix: bool) -> usize {
    let mut flags = 0;
    if imu {
        flags |= SENSOR_IMU;
    }
    if fix {
        flags |= SENSOR_FIX;
    }
    frame_len(Kind::Sensor, precision.float_size(), flags)
}

/// The length of a full actuator frame with the estimate report.
#[must_use]
pub const fn estimate_frame_size(precision: Precision) -> usize {
    frame_len(
        Kind::Actuator,
        precision.float_size(),
        ACT_FULL | ACT_ESTIMATE,
    )
}

/// A frame as received: the frame, and what its signature says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Received<T> {
    /// The frame.
    pub frame: Frame<T>,
    /// Its signature.
    pub signature: Signature,
}

const ACT_FULL: u8 = 1;
const ACT_INTERRUPT: u8 = 1 << 1;
const ACT_SAFE: u8 = 1 << 2;
const ACT_REBOUND: u8 = 1 << 3;
/// The full telemetry carries the estimate report (only with `ACT_FULL`).
const ACT_ESTIMATE: u8 = 1 << 4;
const SENSOR_CONTACT: u8 = 1;
const SENSOR_INTERRUPT: u8 = 1 << 1;
/// The frame carries an IMU sample.
const SENSOR_IMU: u8 = 1 << 2;
/// The frame carries a position fix.
const SENSOR_FIX: u8 = 1 << 3;

pub(crate) const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

fn header(w: &mut Writer<'_>, kind: Kind, precision: Precision, signed: bool) {
    w.u8(MAGIC);
    w.u8(VERSION);
    w.u8(kind as u8 | if signed { SIGNED } else { 0 });
    w.u8(precision_byte(precision));
}

fn fault_code(fault: Option<FaultKind>) -> u8 {
    fault
        .and_then(|kind| FaultKind::ALL.iter().position(|k| *k == kind))
        .and_then(|i| u8::try_from(i + 1).ok())
        .unwrap_or(0)
}

fn write_state<T: WireReal>(w: &mut Writer<'_>, s: &State<T>) {
    for v in s.to_array() {
        w.real(v);
    }
}

fn write_contact<T: WireReal>(w: &mut Writer<'_>, s: &ContactState<T>) {
    for v in [s.theta, s.thetadot, s.beta, s.betadot] {
        w.real(v);
    }
}

/// A sensor frame's payload: session, counter, flags, time, impact count and state.
fn write_sensor<T: WireReal>(w: &mut Writer<'_>, m: &SensorMessage<T>) {
    w.u32(m.session);
    w.u32(m.counter);
    let mut flags = 0;
    if m.frame.contact {
        flags |= SENSOR_CONTACT;
    }
    if m.interrupt {
        flags |= SENSOR_INTERRUPT;
    }
    if m.frame.imu.is_some() {
        flags |= SENSOR_IMU;
    }
    if m.frame.fix.is_some() {
        flags |= SENSOR_FIX;
    }
    w.u8(flags);
    w.i64(m.frame.time_nanos);
    w.u32(m.frame.impact_count);
    write_state(w, &m.frame.state);
    if let Some(imu) = &m.frame.imu {
        for v in [imu.gyro, imu.accel_x, imu.accel_z] {
            w.real(v);
        }
    }
    if let Some(fix) = &m.frame.fix {
        w.i64(fix.taken_nanos);
        for v in [fix.x, fix.z, fix.theta] {
            w.real(v);
        }
    }
}

const fn status_code(status: EstimateStatus) -> u8 {
    match status {
        EstimateStatus::Initialising => 0,
        EstimateStatus::Valid => 1,
        EstimateStatus::Diverged => 2,
    }
}

fn write_estimate<T: WireReal>(w: &mut Writer<'_>, e: &EstimateReport<T>) {
    let t = &e.estimator;
    w.u8(status_code(e.status));
    w.u8(u8::from(t.rejected));
    w.u32(t.fused);
    w.u32(t.rejections);
    w.u32(t.skipped);
    write_state(w, &e.state);
    w.real(e.wall);
    for v in t.biases.iter().chain(&t.variances).chain(&t.innovations) {
        w.real(*v);
    }
}

/// An actuator frame's payload: session, counter, flags, mode, phase, transitions, faults and
/// command, and with `full` the rest of the telemetry.
fn write_actuator<T: WireReal>(w: &mut Writer<'_>, m: &ActuatorMessage<T>) {
    let t = &m.telemetry;
    w.u32(m.session);
    w.u32(m.counter);
    let mut flags = 0;
    let estimate = m.estimate.filter(|_| m.full);
    for (set, bit) in [
        (m.full, ACT_FULL),
        (t.interrupt, ACT_INTERRUPT),
        (t.safe_command, ACT_SAFE),
        (t.rebound, ACT_REBOUND),
        (estimate.is_some(), ACT_ESTIMATE),
    ] {
        if set {
            flags |= bit;
        }
    }
    w.u8(flags);
    w.u8(match t.mode {
        Mode::FreeFlight => 0,
        Mode::Contact => 1,
    });
    w.u8(t.phase);
    w.u8(t.transitions);
    w.bytes(&t.entered);
    w.u16(t.faults.bits());
    w.u8(fault_code(t.new_fault));
    w.real(t.command.thrust);
    w.real(t.command.flap);
    if m.full {
        w.i64(t.time_nanos);
        w.u64(t.ticks);
        w.i64(t.phase_entered_nanos);
        w.u32(t.impacts);
        for v in [t.law.value, t.law.rate, t.law.accel, t.law.jerk, t.law.snap] {
            w.real(v);
        }
        write_state(w, &t.reference);
        write_contact(w, &t.contact_reference);
        w.real(t.reference_input.thrust);
        w.real(t.reference_input.flap);
        write_state(w, &t.error);
        write_contact(w, &t.contact_error);
        w.real(t.lateral_force);
    }
    if let Some(e) = &estimate {
        write_estimate(w, e);
    }
}

/// Ends the frame of `len` bytes at the start of `out` with its CRC, and with `signature` its
/// timestamp and tag; returns the frame's length (`None` if `out` is shorter).
fn seal(out: &mut [u8], len: usize, signature: Option<(&LinkKey, u64)>) -> Option<usize> {
    let crc = CRC.checksum(out.get(..len)?);
    out.get_mut(len..len.checked_add(CRC_LEN)?)?
        .copy_from_slice(&crc.to_le_bytes());
    let len = len + CRC_LEN;
    let Some((key, timestamp)) = signature else {
        return Some(len);
    };
    let stamped = len.checked_add(8)?;
    out.get_mut(len..stamped)?
        .copy_from_slice(&timestamp.to_le_bytes());
    let tag = key.tag(out.get(..stamped)?);
    out.get_mut(stamped..stamped.checked_add(8)?)?
        .copy_from_slice(&tag.to_le_bytes());
    Some(stamped + 8)
}

impl<T: WireReal> Frame<T> {
    /// The frame's bytes (header, payload, CRC) into `out`, before COBS. Returns the length;
    /// `None` if `out` is shorter ([`MAX_FRAME_LEN`] always suffices).
    #[must_use]
    pub fn write_raw(&self, out: &mut [u8]) -> Option<usize> {
        self.write(out, None)
    }

    /// The frame signed with `key` at `timestamp` (the header's kind byte with [`SIGNED`],
    /// payload, CRC, timestamp, tag) into `out`, before COBS. Returns the length; `None` if
    /// `out` is shorter ([`MAX_FRAME_LEN`] always suffices).
    #[must_use]
    pub fn write_signed(&self, out: &mut [u8], key: &LinkKey, timestamp: u64) -> Option<usize> {
        self.write(out, Some((key, timestamp)))
    }

    /// The header and payload, then [`seal`]: the CRC, and with `signature` the timestamp and
    /// tag; the answers of a flight computer through [`Frame::write_answer`], which a flight
    /// computer's side calls alone.
    pub(crate) fn write(
        &self,
        out: &mut [u8],
        signature: Option<(&LinkKey, u64)>,
    ) -> Option<usize> {
        if matches!(
            self,
            Self::HelloReply(_) | Self::Actuator(_) | Self::UploadAck(_) | Self::ParamReply(_)
        ) {
            return self.write_answer(out, signature);
        }
        let signed = signature.is_some();
        let mut w = Writer::new(out);
        match self {
            Self::Hello(hello) => {
                header(&mut w, Kind::Hello, hello.precision, signed);
                w.u32(hello.session);
                w.i64(hello.period_nanos);
                w.u64(hello.plan_hash);
                w.u64(hello.parameter_hash);
                w.u8(u8::from(hello.telemetry));
            }
            Self::Sensor(m) => {
                header(&mut w, Kind::Sensor, T::PRECISION, signed);
                write_sensor(&mut w, m);
            }
            Self::Bye { session } => {
                header(&mut w, Kind::Bye, T::PRECISION, signed);
                w.u32(*session);
            }
            Self::Upload(m) => {
                header(&mut w, Kind::Upload, T::PRECISION, signed);
                w.u32(m.session);
                w.u8(m.index);
                w.u8(m.count);
                w.u8(m.len);
                w.bytes(m.record());
            }
            Self::Param(m) => {
                header(&mut w, Kind::Param, T::PRECISION, signed);
                w.u32(m.session);
                w.u8(match m.op {
                    ParamOp::Get => 0,
                    ParamOp::Find => 1,
                    ParamOp::Set => 2,
                });
                w.u8(m.index);
                let name = m.name.as_bytes();
                w.u8(u8::try_from(name.len()).unwrap_or(0));
                w.real(m.value);
                w.bytes(name);
            }
            _ => return None,
        }
        let len = w.finish()?;
        seal(out, len, signature)
    }

    /// [`Frame::write`] of the frames a flight computer answers with (`None` for the others):
    /// a function of its own, so that an image that only answers holds only these.
    pub(crate) fn write_answer(
        &self,
        out: &mut [u8],
        signature: Option<(&LinkKey, u64)>,
    ) -> Option<usize> {
        let signed = signature.is_some();
        let mut w = Writer::new(out);
        match self {
            Self::HelloReply(reply) => {
                header(&mut w, Kind::HelloReply, reply.precision, signed);
                w.u8(reply.refusal.map_or(0, Refusal::code));
                w.u32(reply.session);
                w.i64(reply.period_nanos);
                w.u64(reply.plan_hash);
                w.u64(reply.parameter_hash);
            }
            Self::Actuator(m) => {
                header(&mut w, Kind::Actuator, T::PRECISION, signed);
                write_actuator(&mut w, m);
            }
            Self::UploadAck(a) => {
                header(&mut w, Kind::UploadAck, T::PRECISION, signed);
                w.u32(a.session);
                w.u8(a.index);
                w.u8(a.status.code());
                let text = a.text.as_bytes();
                w.u8(u8::try_from(text.len()).unwrap_or(0));
                w.u64(a.plan_hash);
                w.u64(a.parameter_hash);
                w.bytes(text);
            }
            Self::ParamReply(a) => {
                header(&mut w, Kind::ParamReply, T::PRECISION, signed);
                w.u32(a.session);
                w.u8(a.status.code());
                w.u8(a.index);
                let text = a.text.as_bytes();
                w.u8(u8::try_from(text.len()).unwrap_or(0));
                w.u8(a.count);
                w.u64(a.parameter_hash);
                w.real(a.value);
                w.bytes(text);
            }
            _ => return None,
        }
        let len = w.finish()?;
        seal(out, len, signature)
    }

    /// Decodes an unsigned frame from its bytes (after COBS, without the delimiter): as
    /// [`Frame::open`] without a key, and a signed frame is [`DecodeError::Signed`].
    ///
    /// # Errors
    /// Why the bytes are not an unsigned frame.
    pub fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let received = Self::open(bytes, None)?;
        match received.signature {
            Signature::Unsigned => Ok(received.frame),
            _ => Err(DecodeError::Signed),
        }
    }

    /// Decodes a frame from its bytes (after COBS, without the delimiter), checking a signature
    /// with `key`. Checks, in order: the length of a header and CRC, the magic byte, the
    /// version (a frame of another version with a valid CRC is [`DecodeError::Version`]), the
    /// kind, the precision byte, the length the kind, precision and signature give, the CRC,
    /// the tag (with a key), that sensor and actuator frames are of precision `T`, and every
    /// field's range. Without a key a signed frame is decoded and said
    /// [`Signature::Unchecked`]; with one, an unsigned frame is decoded and said
    /// [`Signature::Unsigned`]: what to accept is the session's rule ([`crate::Server`]).
    /// Whether a verified timestamp is new is for [`crate::Signer::accept`].
    ///
    /// # Errors
    /// Why the bytes are not a frame, or [`DecodeError::Signature`] for a tag that does not
    /// check with `key`.
    pub fn open(bytes: &[u8], key: Option<&LinkKey>) -> Result<Received<T>, DecodeError> {
        Self::open_as(bytes, key, Reading::Any)
    }

    /// [`Frame::open`] for a reader that takes only some kinds: a frame of another kind is
    /// [`DecodeError::Kind`] once its CRC and signature check, and its fields are never read
    /// (so a flight computer's image holds no reader of the frames it only sends).
    pub(crate) fn open_as(
        bytes: &[u8],
        key: Option<&LinkKey>,
        reading: Reading,
    ) -> Result<Received<T>, DecodeError> {
        let length = bytes.len();
        let (&magic, &version, &kind_byte, &precision_byte) =
            match (bytes.first(), bytes.get(1), bytes.get(2), bytes.get(3)) {
                (Some(a), Some(b), Some(c), Some(d)) if length >= HEADER_LEN + CRC_LEN => {
                    (a, b, c, d)
                }
                _ => {
                    return Err(DecodeError::Truncated {
                        length,
                        expected: HEADER_LEN + CRC_LEN,
                    });
                }
            };
        if magic != MAGIC {
            return Err(DecodeError::Magic(magic));
        }
        let signed = kind_byte & SIGNED != 0;
        let kind_byte = kind_byte & !SIGNED;
        let tail = if signed { SIGNATURE_LEN } else { 0 };
        // The frame up to and with its CRC.
        let body = bytes.get(..length.saturating_sub(tail)).unwrap_or_default();
        if version != VERSION {
            check_crc(body)?;
            return Err(DecodeError::Version {
                version,
                kind: kind_byte,
            });
        }
        let kind = Kind::from_byte(kind_byte).ok_or(DecodeError::Kind(kind_byte))?;
        let precision =
            precision_of_byte(precision_byte).ok_or(DecodeError::Precision(precision_byte))?;
        // The flags byte says which optional parts the frame carries (a byte the CRC checks
        // next; a flag that is not one is refused by the field's reader).
        let flags = match kind {
            Kind::Actuator => bytes.get(ACTUATOR_FLAGS_AT).copied().unwrap_or(0),
            Kind::Sensor => bytes.get(SENSOR_FLAGS_AT).copied().unwrap_or(0),
            Kind::Upload | Kind::UploadAck | Kind::Param | Kind::ParamReply => {
                bytes.get(UPLOAD_LEN_AT).copied().unwrap_or(0)
            }
            _ => 0,
        };
        let expected = frame_len(kind, precision.float_size(), flags) + tail;
        if length != expected && signed {
            // A signed frame whose flags do not match its length: a forger's flipped flag (the
            // CRC mended) is the signature's to refuse, as any other altered bit is.
            if let Some(key) = key {
                verify(bytes, key)?;
            }
        }
        if length < expected {
            return Err(DecodeError::Truncated { length, expected });
        }
        if length > expected {
            return Err(DecodeError::TrailingBytes { length, expected });
        }
        check_crc(body)?;
        let signature = match (signed, key) {
            (false, _) => Signature::Unsigned,
            (true, None) => Signature::Unchecked,
            (true, Some(key)) => Signature::Verified(verify(bytes, key)?),
        };
        if matches!(
            kind,
            Kind::Sensor
                | Kind::Actuator
                | Kind::Bye
                | Kind::Upload
                | Kind::UploadAck
                | Kind::Param
                | Kind::ParamReply
        ) && precision != T::PRECISION
        {
            return Err(DecodeError::Precision(precision_byte));
        }
        let length = body.len();
        let mut r = Reader::new(bytes.get(HEADER_LEN..length - CRC_LEN).unwrap_or_default());
        let to_computer = matches!(
            kind,
            Kind::Hello | Kind::Sensor | Kind::Bye | Kind::Upload | Kind::Param
        );
        if reading == Reading::ToComputer && !to_computer {
            return Err(DecodeError::Kind(kind_byte));
        }
        let frame = match kind {
            Kind::Hello => Self::Hello(read_hello(&mut r, precision)?),
            Kind::HelloReply => Self::HelloReply(read_reply(&mut r, precision)?),
            Kind::Sensor => Self::Sensor(read_sensor(&mut r)?),
            Kind::Actuator => Self::Actuator(read_actuator(&mut r)?),
            Kind::Bye => Self::Bye { session: r.u32() },
            Kind::Upload => Self::Upload(read_upload(&mut r)),
            Kind::UploadAck => Self::UploadAck(read_upload_ack(&mut r)?),
            Kind::Param => Self::Param(read_param(&mut r)?),
            Kind::ParamReply => Self::ParamReply(read_param_reply(&mut r)?),
        };
        if r.complete() {
            Ok(Received { frame, signature })
        } else {
            Err(DecodeError::Truncated { length, expected })
        }
    }
}
