//! The flight computer's side of the link: a loop that answers the simulator, the same on a
//! desktop process (`dfmav fc`) and on a board.
//!
//! A session belongs to the simulator whose `Hello` opened it: every later frame carries its
//! session id, and a frame of any other session (a stranger's `Hello`, `Bye` or sensor frame)
//! is dropped and counted ([`Poll::Foreign`]), unanswered. Nothing but the session's own `Bye`
//! (or the host's [`Server::end_session`], after its idle timeout) ends it.

use dfmav_control::{Config, ConfigError, FlightComputer};

use crate::WireReal;
use crate::error::DecodeError;
use crate::frame::{
    ActuatorMessage, Frame, Hello, HelloReply, Kind, MAX_WIRE_LEN, Refusal, SensorMessage,
};
use crate::framing::{FrameReader, encode};
use crate::hash::{parameter_hash, plan_hash};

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
    /// The simulator ended the session.
    Ended,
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
}

#[derive(Clone, Copy, Debug)]
struct Session {
    id: u32,
    telemetry: bool,
    /// The counter of the last sensor frame evaluated.
    last: Option<u32>,
    reply: [u8; MAX_WIRE_LEN],
    reply_len: usize,
}

/// The flight computer behind the link, with the session state.
#[derive(Clone, Debug)]
pub struct Server<T, const N: usize> {
    fresh: FlightComputer<T, N>,
    computer: FlightComputer<T, N>,
    period_nanos: i64,
    plan_hash: u64,
    parameter_hash: u64,
    session: Option<Session>,
    reader: FrameReader,
    stats: ServerStats,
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
        let computer = FlightComputer::new(config)?;
        Ok(Self {
            fresh: computer,
            computer,
            period_nanos: config.period_nanos,
            plan_hash: plan_hash(&config.plan),
            parameter_hash: parameter_hash(config),
            session: None,
            reader: FrameReader::new(),
            stats: ServerStats::default(),
        })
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
            if let Some(result) = self.reader.push::<T>(byte) {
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
        for &byte in datagram {
            if let Some(result) = self.reader.push::<T>(byte) {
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

    fn send<IO: ByteIo>(io: &mut IO, frame: &Frame<T>) -> Result<(), IO::Error> {
        let mut out = [0_u8; MAX_WIRE_LEN];
        // Every frame fits MAX_WIRE_LEN; a failure here would be a bug in the layout, and
        // the simulator's retry then times out rather than the firmware stopping.
        if let Ok(len) = encode(frame, &mut out) {
            io.write_bytes(out.get(..len).unwrap_or_default())?;
        }
        Ok(())
    }

    fn handle<IO: ByteIo>(
        &mut self,
        result: Result<Frame<T>, DecodeError>,
        io: &mut IO,
    ) -> Result<Poll, IO::Error> {
        let frame = match result {
            Ok(frame) => frame,
            // A stranger's `Hello` of another version while a session is open: not answered.
            Err(DecodeError::Version { kind, .. })
                if kind == Kind::Hello as u8 && self.session.is_some() =>
            {
                self.stats.foreign += 1;
                return Ok(Poll::Foreign);
            }
            Err(DecodeError::Version { kind, .. }) if kind == Kind::Hello as u8 => {
                // Refused in this side's version, so the simulator can say which one it is.
                self.stats.handshakes += 1;
                Self::send(io, &self.reply(None, Some(Refusal::Version)))?;
                return Ok(Poll::Handshake(Some(Refusal::Version)));
            }
            Err(error) => {
                self.stats.rejected += 1;
                return Ok(Poll::Rejected(error));
            }
        };
        match frame {
            Frame::Hello(hello) if self.session.is_some_and(|s| s.id != hello.session) => {
                // Another simulator while a session is open: it learns nothing, and the
                // session goes on.
                self.stats.foreign += 1;
                Ok(Poll::Foreign)
            }
            Frame::Hello(hello) => {
                self.stats.handshakes += 1;
                let refusal = if hello.precision != T::PRECISION {
                    Some(Refusal::Precision)
                } else if hello.period_nanos != self.period_nanos {
                    Some(Refusal::Period)
                } else if hello.plan_hash != self.plan_hash {
                    Some(Refusal::Plan)
                } else if hello.parameter_hash != self.parameter_hash {
                    Some(Refusal::Parameters)
                } else {
                    None
                };
                if refusal.is_none() && self.session.is_none_or(|s| s.id != hello.session) {
                    self.computer = self.fresh;
                    self.session = Some(Session {
                        id: hello.session,
                        telemetry: hello.telemetry,
                        last: None,
                        reply: [0; MAX_WIRE_LEN],
                        reply_len: 0,
                    });
                } else if refusal.is_some() {
                    self.session = None;
                }
                Self::send(io, &self.reply(Some(&hello), refusal))?;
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
            Frame::HelloReply(_) | Frame::Actuator(_) => {
                self.stats.rejected += 1;
                Ok(Poll::Rejected(DecodeError::Kind(match frame {
                    Frame::HelloReply(_) => Kind::HelloReply as u8,
                    _ => Kind::Actuator as u8,
                })))
            }
        }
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
                io.write_bytes(session.reply.get(..session.reply_len).unwrap_or_default())?;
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
        });
        session.last = Some(counter);
        session.reply_len = encode(&answer, &mut session.reply).unwrap_or(0);
        self.stats.evaluated += 1;
        io.write_bytes(session.reply.get(..session.reply_len).unwrap_or_default())?;
        Ok(Poll::Evaluated(counter))
    }
}
