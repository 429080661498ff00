//! The flight computer as a desktop process (`dfmav fc`): the `dfmav-link` serving loop that
//! firmware runs, over a [`Transport`].

use std::time::{Duration, Instant};

use dfmav_control::Config;
use dfmav_link::{ByteIo, MAX_WIRE_LEN, Poll, Precision, Server, ServerStats, WireReal};

use dfmav_link::config_as;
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
    /// The refusal that ended the serving (`None`: the session ended with `Bye`).
    pub refused: Option<dfmav_link::Refusal>,
}

/// Serves the flight computer of `config` (rounded to `precision`) over `transport` until
/// the simulator ends the session, a handshake is refused (the report says why), or nothing
/// arrives for `idle_timeout`.
///
/// # Errors
/// A configuration the flight computer rejects, a transport failure, or the idle timeout.
pub fn serve(
    config: &Config<f64, MAX_PHASES>,
    precision: Precision,
    transport: &mut dyn Transport,
    idle_timeout: Option<Duration>,
) -> Result<ServeReport, LinkError> {
    match precision {
        Precision::F64 => serve_as::<f64>(config_as(config), transport, idle_timeout),
        Precision::F32 => serve_as::<f32>(config_as(config), transport, idle_timeout),
    }
}

fn serve_as<T: WireReal>(
    config: Config<T, MAX_PHASES>,
    transport: &mut dyn Transport,
    idle_timeout: Option<Duration>,
) -> Result<ServeReport, LinkError> {
    let mut server = Server::new(&config).map_err(LinkError::Config)?;
    let mut io = TransportIo {
        transport,
        buffer: [0; 4 * MAX_WIRE_LEN],
        at: 0,
        len: 0,
    };
    let mut last_frame = Instant::now();
    loop {
        let poll = server.poll(&mut io).map_err(|source| LinkError::Io {
            context: "the link to the simulator failed".into(),
            source,
        })?;
        match poll {
            Poll::Ended => {
                return Ok(ServeReport {
                    stats: server.stats(),
                    refused: None,
                });
            }
            Poll::Idle => {
                if let Some(limit) = idle_timeout
                    && last_frame.elapsed() > limit
                {
                    return Err(LinkError::Idle(limit.as_secs_f64()));
                }
            }
            Poll::Handshake(Some(refusal)) => {
                // A desktop process stops here and says why; firmware's `Server::serve` keeps
                // waiting for a simulator it can serve.
                return Ok(ServeReport {
                    stats: server.stats(),
                    refused: Some(refusal),
                });
            }
            _ => last_frame = Instant::now(),
        }
    }
}
