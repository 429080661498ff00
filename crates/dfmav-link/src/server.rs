//! The flight computer's side of the link: a loop that answers the simulator, the same on a
//! desktop process (`dfmav fc`) and on a board.
//!
//! A session belongs to the simulator whose `Hello` opened it: every later frame carries its
//! session id, and a frame of any other session (a stranger's `Hello`, `Bye` or sensor frame)
//! is dropped and counted ([`Poll::Foreign`]), unanswered. Nothing but the session's own `Bye`
//! (or the host's [`Server::end_session`], after its idle timeout) ends it.
//!
//! A keyed server ([`Server::keyed`]) accepts only frames signed with its key, each later than
//! the last ([`crate::Signer`]), and signs every frame it sends. A frame that fails the rule
//! is dropped and counted ([`Poll::Unauthenticated`], [`Poll::Replayed`]); only an unsigned
//! `Hello` while no session is open is answered, with a refusal that carries nothing of this
//! side's configuration ([`Refusal::Authentication`]).

use dfmav_control::{Config, ConfigError, FlightComputer};

use crate::WireReal;
use crate::error::DecodeError;
use crate::frame::{
    ActuatorMessage, Frame, Hello, HelloReply, Kind, MAX_FRAME_LEN, MAX_WIRE_LEN, ParamOp,
    ParamReply, ParamRequest, ParamStatus, Received, Refusal, SensorMessage, UploadAck,
    UploadMessage, UploadStatus,
};
use crate::framing::{FrameReader, encode_answer, stuff_raw};
use crate::hash::{parameter_hash, plan_hash};
use crate::param;
use crate::sign::{LinkKey, Signature, Signer, restamp};
use crate::upload::{HEADER_RECORDS, Text, Upload, describe_config_error, read_record};

/// The byte transport under the link: a UART, a USB CDC endpoint, a socket.
///
/// Contract: [`ByteIo::read_byte`] returns `Ok(None)` when no byte arrived, at once
/// (non-blocking) or after the implementation's own timeout, so that a caller can do other
/// work and never waits forever; [`ByteIo::write_bytes`] sends a whole frame (for a datagram
/// transport, one datagram per call).
pub trait ByteIo {
    /// A transport failure (the link is gone).
    type Error;
    /// The next received byte, if one arrived.
    ///
    /// # Errors
    /// The transport failed or was closed.
    fn read_byte(&mut self) -> Result<Option<u8>, Self::Error>;
    /// Sends `bytes`, all of them.
    ///
    /// # Errors
    /// The transport failed or was closed.
    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), Self::Error>;
}

/// What one [`Server::poll`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Poll {
    /// No whole frame arrived.
    Idle,
    /// A `Hello` was answered: `None` accepted (the flight computer was reset unless the
    /// session was already open), `Some` refused.
    Handshake(Option<Refusal>),
    /// A sensor frame was evaluated and answered.
    Evaluated(u32),
    /// A retry of the last sensor frame: its cached answer was sent again, nothing evaluated.
    Repeated(u32),
    /// A sensor frame out of sequence (replayed or reordered) was dropped.
    OutOfSequence(u32),
    /// A sensor frame before any accepted handshake was dropped.
    NoSession,
    /// A frame of another session (a `Hello` while a session is open, a sensor frame or a
    /// `Bye` with another session id) was dropped unanswered; the session goes on.
    Foreign,
    /// Bytes that are not a frame were dropped.
    Rejected(DecodeError),
    /// A frame that is not signed with this side's key (or is signed, and this side has no
    /// key) was dropped unanswered.
    Unauthenticated,
    /// A signed frame whose timestamp is not after the last one accepted was dropped.
    Replayed,
    /// The simulator ended the session.
    Ended,
    /// A record of a configuration upload was answered ([`UploadStatus::Accepted`]: the
    /// uploaded configuration is the one flown from now on).
    Uploaded(UploadStatus),
    /// A parameter request was answered (`set`: whether a value was written).
    Param(ParamStatus, bool),
}

/// Counters of everything the server dropped or repeated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServerStats {
    /// Sensor frames evaluated.
    pub evaluated: u64,
    /// Retries answered from the cache.
    pub repeated: u64,
    /// Out-of-sequence sensor frames dropped.
    pub out_of_sequence: u64,
    /// Frames rejected by the decoder (CRC, COBS, length, fields).
    pub rejected: u64,
    /// Handshakes answered.
    pub handshakes: u64,
    /// Frames of another session dropped unanswered ([`Poll::Foreign`]).
    pub foreign: u64,
    /// Frames dropped for their signature ([`Poll::Unauthenticated`]).
    pub unauthenticated: u64,
    /// Signed frames dropped as played back ([`Poll::Replayed`]).
    pub replayed: u64,
    /// Configuration uploads accepted.
    pub uploads: u64,
    /// Upload records refused (unreadable, invalid, out of order, or during a flight).
    pub upload_refusals: u64,
    /// Parameters written ([`crate::param`]).
    pub param_sets: u64,
    /// Parameter requests refused: a value the validation refused, or any request during a
    /// flight session or an upload.
    pub param_refusals: u64,
}

#[derive(Clone, Copy, Debug)]
struct Session {
    id: u32,
    telemetry: bool,
    /// The counter of the last sensor frame evaluated.
    last: Option<u32>,
    /// Its answer's raw bytes (before COBS; signed if the link is), sent again for a retry.
    reply: [u8; MAX_FRAME_LEN],
    reply_len: usize,
}

/// The flight computer behind the link, with the session state.
///
/// It holds one configuration and the computer built from it (the configuration doubles as
/// the staging area of an upload, so a board holds no second one: an upload refused or
/// abandoned is undone from the computer, which is only rebuilt once a whole upload
/// validates).
#[derive(Clone, Debug)]
pub struct Server<T, const N: usize> {
    /// The flight computer, whose configuration is the one flown or, while an upload is in
    /// progress, the one being received (staged in place: the server holds no second copy).
    computer: FlightComputer<T, N>,
    /// The computer's configuration validated: sessions open only then. Not at a boot with a
    /// configuration that does not validate ([`Server::boot`]), nor after an upload that was
    /// refused or abandoned (part of it is in the computer's configuration), until an upload
    /// or a parameter set makes one that validates.
    flyable: bool,
    period_nanos: i64,
    plan_hash: u64,
    parameter_hash: u64,
    session: Option<Session>,
    upload: Option<Upload>,
    reader: FrameReader,
    stats: ServerStats,
    signer: Option<Signer>,
}

/// Bytes one [`Server::poll`] reads at most before returning [`Poll::Idle`], so a stream of
/// noise without delimiters cannot hold the caller.
const POLL_BYTES: usize = 2 * MAX_WIRE_LEN;

impl<T: WireReal, const N: usize> Server<T, N> {
    /// A server for the flight computer of `config`.
    ///
    /// # Errors
    /// The configuration's first problem.
    pub fn new(config: &Config<T, N>) -> Result<Self, ConfigError> {
        Self::with_key(config, None)
    }

    /// A server for the flight computer of `config` that accepts and sends only frames signed
    /// with `key` ([`crate::LinkKey`], `docs/hil.md`).
    ///
    /// # Errors
    /// The configuration's first problem.
    pub fn keyed(config: &Config<T, N>, key: LinkKey) -> Result<Self, ConfigError> {
        Self::with_key(config, Some(key))
    }

    /// [`Server::keyed`] with `Some` key, [`Server::new`] with `None`.
    ///
    /// # Errors
    /// The configuration's first problem.
    pub fn with_key(config: &Config<T, N>, key: Option<LinkKey>) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self::boot(config, key))
    }

    /// A server for the flight computer of `config`, without a `Result`: what a board builds
    /// at power-up (the server is kilobytes, and a `Result` around it, or moves out of one,
    /// would put it on the stack again). A configuration that does not validate is not flown:
    /// every `Hello` is refused ([`Refusal::Parameters`]) until an upload or a parameter set
    /// makes it one that does.
    #[must_use]
    pub fn boot(config: &Config<T, N>, key: Option<LinkKey>) -> Self {
        Self {
            flyable: config.validate().is_ok(),
            period_nanos: config.period_nanos,
            plan_hash: plan_hash(&config.plan),
            parameter_hash: parameter_hash(config),
            session: None,
            upload: None,
            reader: FrameReader::new(),
            stats: ServerStats::default(),
            signer: key.map(Signer::new),
            computer: FlightComputer::unvalidated(config),
        }
    }

    /// The configuration flown (while an upload is in progress, or after one was refused:
    /// the one received).
    #[must_use]
    pub fn config(&self) -> &Config<T, N> {
        self.computer.config()
    }

    /// Whether sessions open: the computer's configuration validated (not after an upload
    /// that was refused or abandoned, until a whole one validates).
    #[must_use]
    pub fn flyable(&self) -> bool {
        self.flyable
    }

    /// Whether an upload has started and not ended.
    fn uploading(&self) -> bool {
        self.upload.is_some_and(|u| !u.accepted)
    }

    /// Ends an upload in progress. Part of it is in the computer's configuration, which is
    /// not flown (record 0 made it unflyable) until an upload or a parameter set validates it.
    fn abandon_upload(&mut self) {
        self.upload = None;
    }

    /// The computer's configuration, changed in place, validated and flown from now on: its
    /// hashes and period are the ones the handshake compares.
    fn reconfigure(&mut self) -> Result<(), ConfigError> {
        self.computer.reconfigure()?;
        let config = self.computer.config();
        self.flyable = true;
        self.period_nanos = config.period_nanos;
        self.plan_hash = plan_hash(&config.plan);
        self.parameter_hash = parameter_hash(config);
        Ok(())
    }

    /// A keyed server refuses, from now on, every timestamp at or before `floor` (a host with a
    /// clock gives its time a minute before it started, in the simulator's unit, microseconds
    /// since 1970: a frame recorded before then is refused even by the first session). Nothing
    /// for a server without a key.
    pub fn refuse_until(&mut self, floor: u64) {
        if let Some(signer) = self.signer.as_mut() {
            signer.refuse_until(floor);
        }
    }

    /// The flight computer (its telemetry, supervisor).
    #[must_use]
    pub fn computer(&self) -> &FlightComputer<T, N> {
        &self.computer
    }

    /// What was dropped and repeated so far.
    #[must_use]
    pub fn stats(&self) -> ServerStats {
        self.stats
    }

    /// The plan hash the handshake compares.
    #[must_use]
    pub fn plan_hash(&self) -> u64 {
        self.plan_hash
    }

    /// The parameter hash the handshake compares.
    #[must_use]
    pub fn parameter_hash(&self) -> u64 {
        self.parameter_hash
    }

    /// Reads bytes until a frame is complete (at most a few hundred), handles it and
    /// answers it. Returns [`Poll::Idle`] when the transport has no byte.
    ///
    /// # Errors
    /// The transport's.
    pub fn poll<IO: ByteIo>(&mut self, io: &mut IO) -> Result<Poll, IO::Error> {
        for _ in 0..POLL_BYTES {
            let Some(byte) = io.read_byte()? else {
                return Ok(Poll::Idle);
            };
            let key = self.signer.as_ref().map(Signer::key);
            if let Some(result) = self.reader.push_to_computer::<T>(byte, key) {
                return self.handle(result, io);
            }
        }
        Ok(Poll::Idle)
    }

    /// Handles one datagram: a datagram transport carries one frame a datagram, so the frame
    /// reader starts afresh (a stray byte in an earlier datagram cannot spoil this frame) and
    /// anything after the first frame is dropped.
    ///
    /// # Errors
    /// The transport's.
    pub fn receive<IO: ByteIo>(&mut self, datagram: &[u8], io: &mut IO) -> Result<Poll, IO::Error> {
        self.reader = FrameReader::new();
        let mut poll = None;
        let key = self.signer.as_ref().map(Signer::key);
        for &byte in datagram {
            if let Some(result) = self.reader.push_to_computer::<T>(byte, key) {
                poll = Some(result);
                break;
            }
        }
        self.reader = FrameReader::new();
        match poll {
            Some(result) => self.handle(result, io),
            None => {
                self.stats.rejected += 1;
                Ok(Poll::Rejected(DecodeError::Truncated {
                    length: datagram.len(),
                    expected: datagram.len() + 1,
                }))
            }
        }
    }

    /// Ends the session without a `Bye` (the host decided its simulator is gone: an idle
    /// timeout, a closed connection); the next `Hello` may open a new one.
    pub fn end_session(&mut self) {
        self.session = None;
        self.reader = FrameReader::new();
    }

    /// Whether a session is open.
    #[must_use]
    pub fn in_session(&self) -> bool {
        self.session.is_some()
    }

    /// Answers frames until the simulator ends the session ([`Poll::Ended`]).
    ///
    /// # Errors
    /// The transport's.
    pub fn serve<IO: ByteIo>(&mut self, io: &mut IO) -> Result<(), IO::Error> {
        loop {
            if self.poll(io)? == Poll::Ended {
                return Ok(());
            }
        }
    }

    fn reply(&self, hello: Option<&Hello>, refusal: Option<Refusal>) -> Frame<T> {
        Frame::HelloReply(HelloReply {
            precision: T::PRECISION,
            refusal,
            session: hello.map_or(0, |h| h.session),
            period_nanos: self.period_nanos,
            plan_hash: self.plan_hash,
            parameter_hash: self.parameter_hash,
        })
    }

    /// A refusal to a peer that has not shown the key: it says why and nothing else.
    fn blind_reply(session: u32, refusal: Refusal) -> Frame<T> {
        Frame::HelloReply(HelloReply {
            precision: T::PRECISION,
            refusal: Some(refusal),
            session,
            period_nanos: 0,
            plan_hash: 0,
            parameter_hash: 0,
        })
    }

    /// Sends `frame`, signed if this side has a key and `sign` (not for an answer to a peer
    /// that has not shown the key).
    fn send<IO: ByteIo>(
        &mut self,
        io: &mut IO,
        frame: &Frame<T>,
        sign: bool,
    ) -> Result<(), IO::Error> {
        let mut out = [0_u8; MAX_WIRE_LEN];
        // Every frame fits MAX_WIRE_LEN; a failure here would be a bug in the layout, and
        // the simulator's retry then times out rather than the firmware stopping.
        let encoded = match self.signer.as_mut().filter(|_| sign) {
            Some(signer) => {
                let timestamp = signer.next_timestamp(0);
                encode_answer(frame, Some((signer.key(), timestamp)), &mut out)
            }
            None => encode_answer(frame, None, &mut out),
        };
        if let Ok(len) = encoded {
            io.write_bytes(out.get(..len).unwrap_or_default())?;
        }
        Ok(())
    }

    /// Sends a frame's raw bytes (COBS-stuffed and delimited).
    fn transmit<IO: ByteIo>(io: &mut IO, raw: &[u8]) -> Result<(), IO::Error> {
        let mut out = [0_u8; MAX_WIRE_LEN];
        if let Ok(len) = stuff_raw(raw, &mut out) {
            io.write_bytes(out.get(..len).unwrap_or_default())?;
        }
        Ok(())
    }

    /// Applies the signature rule to a decoded frame: `Some` of what was done with a frame
    /// the rule drops (or refuses), `None` for a frame to handle.
    fn authenticate<IO: ByteIo>(
        &mut self,
        received: &Received<T>,
        io: &mut IO,
    ) -> Result<Option<Poll>, IO::Error> {
        match (received.signature, self.signer.as_mut()) {
            (Signature::Unsigned, None) => Ok(None),
            (Signature::Verified(timestamp), Some(signer)) => {
                if signer.accept(timestamp).is_ok() {
                    Ok(None)
                } else {
                    self.stats.replayed += 1;
                    Ok(Some(Poll::Replayed))
                }
            }
            _ => match received.frame {
                // Unsigned at a keyed side, or signed at a side without a key: the only answer
                // is to a `Hello` while no session is open, so that a simulator with the wrong
                // setting hears why, and learns nothing else.
                Frame::Hello(hello) if self.session.is_none() => {
                    self.stats.handshakes += 1;
                    let refusal = Refusal::Authentication;
                    self.send(io, &Self::blind_reply(hello.session, refusal), false)?;
                    Ok(Some(Poll::Handshake(Some(refusal))))
                }
                _ => {
                    self.stats.unauthenticated += 1;
                    Ok(Some(Poll::Unauthenticated))
                }
            },
        }
    }

    fn handle<IO: ByteIo>(
        &mut self,
        result: Result<Received<T>, DecodeError>,
        io: &mut IO,
    ) -> Result<Poll, IO::Error> {
        let received = match result {
            Ok(received) => received,
            // A stranger's `Hello` of another version while a session is open: not answered.
            Err(DecodeError::Version { kind, .. })
                if kind == Kind::Hello as u8 && self.session.is_some() =>
            {
                self.stats.foreign += 1;
                return Ok(Poll::Foreign);
            }
            Err(DecodeError::Version { kind, .. }) if kind == Kind::Hello as u8 => {
                // Refused in this side's version, so the simulator can say which one it is; a
                // keyed side cannot check the signature of another version, so it says
                // nothing of its configuration.
                self.stats.handshakes += 1;
                let reply = if self.signer.is_some() {
                    Self::blind_reply(0, Refusal::Version)
                } else {
                    self.reply(None, Some(Refusal::Version))
                };
                self.send(io, &reply, false)?;
                return Ok(Poll::Handshake(Some(Refusal::Version)));
            }
            Err(DecodeError::Signature) => {
                self.stats.unauthenticated += 1;
                return Ok(Poll::Unauthenticated);
            }
            Err(error) => {
                self.stats.rejected += 1;
                return Ok(Poll::Rejected(error));
            }
        };
        if let Some(dropped) = self.authenticate(&received, io)? {
            return Ok(dropped);
        }
        let frame = received.frame;
        match frame {
            Frame::Hello(hello) if self.session.is_some_and(|s| s.id != hello.session) => {
                // Another simulator while a session is open: it learns nothing, and the
                // session goes on.
                self.stats.foreign += 1;
                Ok(Poll::Foreign)
            }
            Frame::Hello(hello) => {
                self.stats.handshakes += 1;
                self.abandon_upload();
                let refusal = if hello.precision != T::PRECISION {
                    Some(Refusal::Precision)
                } else if hello.period_nanos != self.period_nanos {
                    Some(Refusal::Period)
                } else if hello.plan_hash != self.plan_hash {
                    Some(Refusal::Plan)
                } else if hello.parameter_hash != self.parameter_hash || !self.flyable {
                    Some(Refusal::Parameters)
                } else {
                    None
                };
                let refusal = match refusal {
                    None if self.session.is_none_or(|s| s.id != hello.session) => {
                        // The computer afresh, built in place from the configuration flown.
                        self.computer
                            .reconfigure()
                            .err()
                            .map(|_| Refusal::Parameters)
                    }
                    other => other,
                };
                if refusal.is_none() && self.session.is_none_or(|s| s.id != hello.session) {
                    self.session = Some(Session {
                        id: hello.session,
                        telemetry: hello.telemetry,
                        last: None,
                        reply: [0; MAX_FRAME_LEN],
                        reply_len: 0,
                    });
                } else if refusal.is_some() {
                    self.session = None;
                }
                let reply = self.reply(Some(&hello), refusal);
                self.send(io, &reply, true)?;
                Ok(Poll::Handshake(refusal))
            }
            Frame::Sensor(message) => self.sensor(message, io),
            Frame::Bye { session } if self.session.is_some_and(|s| s.id == session) => {
                self.session = None;
                Ok(Poll::Ended)
            }
            Frame::Bye { .. } => {
                self.stats.foreign += 1;
                Ok(Poll::Foreign)
            }
            Frame::Upload(message) => self.upload(&message, io),
            Frame::Param(request) => self.param(&request, io),
            Frame::HelloReply(_)
            | Frame::Actuator(_)
            | Frame::UploadAck(_)
            | Frame::ParamReply(_) => {
                self.stats.rejected += 1;
                Ok(Poll::Rejected(DecodeError::Kind(match frame {
                    Frame::HelloReply(_) => Kind::HelloReply as u8,
                    Frame::UploadAck(_) => Kind::UploadAck as u8,
                    Frame::ParamReply(_) => Kind::ParamReply as u8,
                    _ => Kind::Actuator as u8,
                })))
            }
        }
    }

    /// Answers one upload record: reads it into the staging configuration, and after the
    /// last one validates the whole and rebuilds the computer from it.
    fn upload<IO: ByteIo>(
        &mut self,
        message: &UploadMessage,
        io: &mut IO,
    ) -> Result<Poll, IO::Error> {
        let index = usize::from(message.index);
        let count = usize::from(message.count);
        let mut text = Text::new();
        let status = if self.session.is_some() {
            text.push("a flight session is open: the configuration changes only between flights");
            UploadStatus::Busy
        } else {
            match self.upload {
                Some(u) if index != 0 && u.session != message.session => {
                    // Another simulator's upload is in progress: this one learns nothing.
                    self.stats.foreign += 1;
                    return Ok(Poll::Foreign);
                }
                // A retry of the record answered last: the same answer again.
                Some(u) if index > 0 && index + 1 == u.received && count == u.count => {
                    if u.accepted {
                        UploadStatus::Accepted
                    } else {
                        UploadStatus::Stored
                    }
                }
                Some(u) if index > 0 && (index != u.received || count != u.count) => {
                    text.push("expected record ");
                    text.decimal(u32::try_from(u.received).unwrap_or(u32::MAX));
                    UploadStatus::OutOfOrder
                }
                None if index > 0 => {
                    text.push("expected record 0: no upload is in progress");
                    UploadStatus::OutOfOrder
                }
                _ => self.read(message, &mut text),
            }
        };
        if !matches!(status, UploadStatus::Stored | UploadStatus::Accepted) {
            self.stats.upload_refusals += 1;
        }
        let answer = Frame::UploadAck(UploadAck {
            session: message.session,
            index: message.index,
            status,
            plan_hash: self.plan_hash,
            parameter_hash: self.parameter_hash,
            text,
        });
        self.send(io, &answer, true)?;
        Ok(Poll::Uploaded(status))
    }

    /// Reads a record in order (record 0 starts the upload).
    fn read(&mut self, message: &UploadMessage, text: &mut Text) -> UploadStatus {
        let index = usize::from(message.index);
        let count = usize::from(message.count);
        if index == 0 {
            // From here the configuration is written in place: it is flown again only once a
            // whole upload (or a parameter set) validates it.
            self.flyable = false;
            self.upload = Some(Upload {
                session: message.session,
                received: 0,
                count,
                accepted: false,
            });
        }
        let refuse = |server: &mut Self| {
            server.abandon_upload();
            UploadStatus::Refused
        };
        // A record past the count (after the last one was accepted) is refused before it is
        // read: it would change the configuration flown behind its hashes.
        if self.upload.is_some_and(|u| u.received >= u.count) {
            text.push("more records than the upload announced");
            return refuse(self);
        }
        let phases = match read_record(self.computer.config_mut(), index, message.record()) {
            Ok(phases) => phases,
            Err(error) => {
                error.describe(text);
                return refuse(self);
            }
        };
        if index == 0 && count != HEADER_RECORDS + usize::from(phases) {
            text.push("plan: the upload's record count does not match its phases");
            return refuse(self);
        }
        let Some(upload) = self.upload.as_mut() else {
            return refuse(self);
        };
        upload.received += 1;
        if upload.received < upload.count {
            return UploadStatus::Stored;
        }
        match self.reconfigure() {
            Ok(()) => {
                if let Some(upload) = self.upload.as_mut() {
                    upload.accepted = true;
                }
                self.stats.uploads += 1;
                UploadStatus::Accepted
            }
            Err(error) => {
                describe_config_error(&error, text);
                refuse(self)
            }
        }
    }

    /// Answers a parameter request: reads one, or writes one and rebuilds the computer with
    /// it, between flights only.
    fn param<IO: ByteIo>(
        &mut self,
        request: &ParamRequest<T>,
        io: &mut IO,
    ) -> Result<Poll, IO::Error> {
        let mut text = Text::new();
        let mut value = T::ZERO;
        let mut written = false;
        let index = match request.op {
            ParamOp::Get => Some(usize::from(request.index)),
            ParamOp::Find | ParamOp::Set => param::index_of(self.config(), request.name.as_bytes()),
        };
        let status = if self.session.is_some() || self.uploading() {
            text.push(if self.session.is_some() {
                "a flight session is open: parameters are read and set between flights"
            } else {
                "a configuration upload is in progress"
            });
            ParamStatus::Busy
        } else if let Some(index) = index.filter(|&k| k < param::count(self.config())) {
            let old = param::get(self.config(), index).unwrap_or(T::ZERO);
            if request.op == ParamOp::Set {
                param::set(self.computer.config_mut(), index, request.value);
                match self.reconfigure() {
                    Ok(()) => {
                        written = true;
                        self.stats.param_sets += 1;
                    }
                    Err(error) => {
                        // The computer is the one of its previous configuration: back to it.
                        param::set(self.computer.config_mut(), index, old);
                        describe_config_error(&error, &mut text);
                    }
                }
            }
            if text.as_bytes().is_empty() {
                value = param::get(self.config(), index).unwrap_or(T::ZERO);
                param::name_of(self.config(), index, &mut text);
                ParamStatus::Value
            } else {
                ParamStatus::Refused
            }
        } else {
            ParamStatus::Unknown
        };
        if matches!(status, ParamStatus::Busy | ParamStatus::Refused) {
            self.stats.param_refusals += 1;
        }
        let answer = Frame::ParamReply(ParamReply {
            session: request.session,
            status,
            index: index.and_then(|k| u8::try_from(k).ok()).unwrap_or(u8::MAX),
            count: u8::try_from(param::count(self.config())).unwrap_or(u8::MAX),
            value,
            parameter_hash: self.parameter_hash,
            text,
        });
        self.send(io, &answer, true)?;
        Ok(Poll::Param(status, written))
    }

    fn sensor<IO: ByteIo>(
        &mut self,
        message: SensorMessage<T>,
        io: &mut IO,
    ) -> Result<Poll, IO::Error> {
        let Some(session) = self.session.as_mut() else {
            self.stats.out_of_sequence += 1;
            return Ok(Poll::NoSession);
        };
        if message.session != session.id {
            self.stats.foreign += 1;
            return Ok(Poll::Foreign);
        }
        let counter = message.counter;
        match session.last {
            Some(last) if counter == last => {
                self.stats.repeated += 1;
                let reply = session
                    .reply
                    .get_mut(..session.reply_len)
                    .unwrap_or_default();
                // Signed afresh: the simulator takes each timestamp once.
                if let Some(signer) = self.signer.as_mut() {
                    let timestamp = signer.next_timestamp(0);
                    restamp(reply, signer.key(), timestamp);
                }
                Self::transmit(io, reply)?;
                return Ok(Poll::Repeated(counter));
            }
            Some(last) if counter != last.wrapping_add(1) => {
                self.stats.out_of_sequence += 1;
                return Ok(Poll::OutOfSequence(counter));
            }
            None if counter != 0 => {
                self.stats.out_of_sequence += 1;
                return Ok(Poll::OutOfSequence(counter));
            }
            _ => {}
        }
        if message.interrupt {
            self.computer.interrupt(&message.frame);
        } else {
            self.computer.tick(&message.frame);
        }
        let answer = Frame::Actuator(ActuatorMessage {
            session: session.id,
            counter,
            full: session.telemetry,
            telemetry: *self.computer.telemetry(),
            estimate: (session.telemetry && self.computer.estimates())
                .then(|| *self.computer.estimate()),
        });
        session.last = Some(counter);
        session.reply_len = match self.signer.as_mut() {
            Some(signer) => {
                let timestamp = signer.next_timestamp(0);
                answer.write_answer(&mut session.reply, Some((signer.key(), timestamp)))
            }
            None => answer.write_answer(&mut session.reply, None),
        }
        .unwrap_or(0);
        self.stats.evaluated += 1;
        Self::transmit(
            io,
            session.reply.get(..session.reply_len).unwrap_or_default(),
        )?;
        Ok(Poll::Evaluated(counter))
    }
}
