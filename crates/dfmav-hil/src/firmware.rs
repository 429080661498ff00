//! The flight computer as a desktop process (`dfmav fc`): the `dfmav-link` serving loop that
//! firmware runs, over a [`Transport`].

use std::time::{Duration, Instant};

use dfmav_control::Config;
use dfmav_link::{
    ByteIo, LinkKey, MAX_WIRE_LEN, ParamStatus, Poll, Precision, Refusal, Server, ServerStats,
    UploadStatus, WireReal,
};

use dfmav_sim::MAX_PHASES;

use crate::{LinkError, Transport};

/// How long one receive waits before the loop checks its idle timeout.
const POLL_INTERVAL: Duration = Duration::from_millis(20);

/// A [`Transport`] as the byte I/O of the serving loop.
struct TransportIo<'a> {
    transport: &'a mut dyn Transport,
    buffer: [u8; 4 * MAX_WIRE_LEN],
    at: usize,
    len: usize,
}

impl ByteIo for TransportIo<'_> {
    type Error = std::io::Error;

    fn read_byte(&mut self) -> Result<Option<u8>, std::io::Error> {
        if self.at >= self.len {
            self.len = self.transport.receive(&mut self.buffer, POLL_INTERVAL)?;
            self.at = 0;
            if self.len == 0 {
                return Ok(None);
            }
        }
        let byte = self.buffer[self.at];
        self.at += 1;
        Ok(Some(byte))
    }

    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), std::io::Error> {
        self.transport.send(bytes)
    }
}

/// What a served session did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ServeReport {
    /// The server's counts.
    pub stats: ServerStats,
    /// Datagrams dropped because they came from another address than the session's
    /// simulator.
    pub dropped_datagrams: u64,
    /// The refusal that ended the serving (`None`: the session ended with `Bye`).
    pub refused: Option<dfmav_link::Refusal>,
}

/// How long the serving loop waits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ServeTimeouts {
    /// End (with [`LinkError::Idle`]) after this long without a valid frame of the session
    /// (or, before one, without an accepted `Hello`). Bytes that are not a valid frame, and
    /// frames of other sessions, do not count: a trickle of noise cannot keep it alive.
    /// `None`: wait for ever.
    pub idle: Option<Duration>,
}

impl Default for ServeTimeouts {
    /// 30 s idle.
    fn default() -> Self {
        Self {
            idle: Some(DEFAULT_IDLE),
        }
    }
}

/// The default idle timeout of `dfmav fc`: 30 s.
pub const DEFAULT_IDLE: Duration = Duration::from_secs(30);

/// How far before its start a keyed `dfmav fc` accepts timestamps: frames recorded earlier are
/// refused even by its first session; a simulator whose clock is further behind is too.
pub const CLOCK_TOLERANCE: Duration = Duration::from_secs(60);

/// Serves the flight computer of `config` (rounded to `precision`) over `transport` until
/// the simulator ends the session, a handshake is refused (the report says why), or no valid
/// frame arrives for the idle timeout.
///
/// A datagram transport is parsed a datagram at a time, and once a session is accepted it is
/// bound to the simulator's address ([`Transport::bind_to_peer`]). With a `key`, only frames
/// signed with it count, each later than the last and than [`CLOCK_TOLERANCE`] before now; a
/// `Hello` refused for its key (a stranger's, or a simulator without the key) does not end the
/// serving.
///
/// # Errors
/// A configuration the flight computer rejects, a transport failure, or the idle timeout.
pub fn serve(
    config: &Config<f64, MAX_PHASES>,
    precision: Precision,
    transport: &mut dyn Transport,
    timeouts: ServeTimeouts,
    key: Option<LinkKey>,
) -> Result<ServeReport, LinkError> {
    match precision {
        Precision::F64 => serve_as::<f64>(config.cast(), transport, timeouts, key),
        Precision::F32 => serve_as::<f32>(config.cast(), transport, timeouts, key),
    }
}

/// Sends through a transport (the write side of the serving loop over datagrams).
struct SendIo<'a>(&'a mut dyn Transport);

impl ByteIo for SendIo<'_> {
    type Error = std::io::Error;

    fn read_byte(&mut self) -> Result<Option<u8>, std::io::Error> {
        Ok(None)
    }

    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), std::io::Error> {
        self.0.send(bytes)
    }
}

fn serve_as<T: WireReal>(
    config: Config<T, MAX_PHASES>,
    transport: &mut dyn Transport,
    timeouts: ServeTimeouts,
    key: Option<LinkKey>,
) -> Result<ServeReport, LinkError> {
    let mut server = Server::with_key(&config, key).map_err(LinkError::Config)?;
    let tolerance = u64::try_from(CLOCK_TOLERANCE.as_micros()).unwrap_or(u64::MAX);
    server.refuse_until(crate::client::now_micros().saturating_sub(tolerance));
    let failed = |source| LinkError::Io {
        context: "the link to the simulator failed".into(),
        source,
    };
    let datagrams = transport.is_datagram();
    let mut datagram = [0_u8; 4 * MAX_WIRE_LEN];
    let mut stream = TransportIo {
        transport,
        buffer: [0; 4 * MAX_WIRE_LEN],
        at: 0,
        len: 0,
    };
    let mut last_frame = Instant::now();
    // A refusal an upload can mend (plan, parameters, period): the serving goes on, and ends
    // with it only if nothing follows within the idle timeout.
    let mut refused = None;
    loop {
        let poll = if datagrams {
            let n = stream
                .transport
                .receive(&mut datagram, POLL_INTERVAL)
                .map_err(failed)?;
            if n == 0 {
                Poll::Idle
            } else {
                server
                    .receive(&datagram[..n], &mut SendIo(&mut *stream.transport))
                    .map_err(failed)?
            }
        } else {
            server.poll(&mut stream).map_err(failed)?
        };
        let report =
            |server: &Server<T, MAX_PHASES>, transport: &dyn Transport, refused| ServeReport {
                stats: server.stats(),
                dropped_datagrams: transport.dropped(),
                refused,
            };
        match poll {
            Poll::Ended => {
                stream.transport.bind_to_peer(false);
                return Ok(report(&server, &*stream.transport, None));
            }
            // Anyone can send a Hello without the key: it is answered, and the serving goes on.
            Poll::Handshake(Some(Refusal::Authentication)) => {}
            Poll::Handshake(Some(
                refusal @ (Refusal::Plan | Refusal::Parameters | Refusal::Period),
            )) => {
                if server.flyable() {
                    eprintln!(
                        "dfmav fc: refused a simulator whose {} differs; waiting for its configuration upload",
                        refusal.describe()
                    );
                } else {
                    eprintln!(
                        "dfmav fc: refused a simulator: no configuration is flown until a whole upload validates (an earlier one was refused or abandoned); waiting for its upload"
                    );
                }
                refused = Some(refusal);
                last_frame = Instant::now();
            }
            Poll::Handshake(Some(refusal)) => {
                // Nothing the simulator can send mends it: a desktop process stops here and
                // says why; firmware's `Server::serve` keeps waiting for a simulator it can
                // serve.
                return Ok(report(&server, &*stream.transport, Some(refusal)));
            }
            Poll::Handshake(None) => {
                stream.transport.bind_to_peer(true);
                refused = None;
                last_frame = Instant::now();
            }
            Poll::Uploaded(status) => {
                if status == UploadStatus::Accepted {
                    eprintln!(
                        "dfmav fc: flying an uploaded configuration (plan hash {:#018x}, parameter hash {:#018x})",
                        server.plan_hash(),
                        server.parameter_hash()
                    );
                }
                last_frame = Instant::now();
            }
            Poll::Param(status, written) => {
                if written {
                    eprintln!(
                        "dfmav fc: a parameter was set (parameter hash now {:#018x})",
                        server.parameter_hash()
                    );
                } else if status == ParamStatus::Busy {
                    eprintln!("dfmav fc: refused a parameter request during a flight session");
                }
                if !server.in_session() {
                    last_frame = Instant::now();
                }
            }
            Poll::Evaluated(_) | Poll::Repeated(_) => last_frame = Instant::now(),
            // Noise, strangers and frames out of sequence keep nothing alive.
            Poll::Idle
            | Poll::Rejected(_)
            | Poll::Foreign
            | Poll::Unauthenticated
            | Poll::Replayed
            | Poll::NoSession
            | Poll::OutOfSequence(_) => {}
        }
        if let Some(limit) = timeouts.idle
            && last_frame.elapsed() > limit
        {
            if refused.is_some() {
                return Ok(report(&server, &*stream.transport, refused));
            }
            return Err(LinkError::Idle(limit.as_secs_f64()));
        }
    }
}
