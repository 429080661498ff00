//! A link address made a transport: the flight computer's side ([`open_server`]) and the
//! simulator's ([`open_client`]).

use std::time::Duration;

use crate::transport::{Pipe, Tcp, TcpServer, Udp, open_serial};
use crate::{LinkAddress, LinkError, Transport};

/// The line `dfmav fc` prints on stderr once it listens: `dfmav fc: listening on ADDRESS`
/// (`--hil-spawn` waits for it to learn the port).
pub const LISTENING: &str = "dfmav fc: listening on ";

fn io_error(context: String) -> impl FnOnce(std::io::Error) -> LinkError {
    move |source| LinkError::Io { context, source }
}

/// Opens the flight computer's side of `address`, and says where a socket listens
/// (`udp://127.0.0.1:PORT`: port 0 asks for a free one) for the [`LISTENING`] line.
///
/// # Errors
/// The address cannot be bound or opened.
pub fn open_server(
    address: &LinkAddress,
) -> Result<(Box<dyn Transport>, Option<String>), LinkError> {
    Ok(match address {
        LinkAddress::Udp(at) => {
            let udp = Udp::bind(*at).map_err(io_error(format!("cannot bind {address}")))?;
            let local = udp
                .local_addr()
                .map_err(io_error(format!("cannot bind {address}")))?;
            (Box::new(udp), Some(format!("udp://{local}")))
        }
        LinkAddress::Tcp(at) => {
            let server =
                TcpServer::bind(*at).map_err(io_error(format!("cannot listen on {address}")))?;
            let local = server
                .local_addr()
                .map_err(io_error(format!("cannot listen on {address}")))?;
            (Box::new(server), Some(format!("tcp://{local}")))
        }
        LinkAddress::Stdio => (
            Box::new(Pipe::stdio().map_err(io_error("cannot use stdin/stdout".into()))?),
            None,
        ),
        LinkAddress::Serial { path, baud } => (open_serial(path, *baud)?, None),
    })
}

/// Opens the simulator's side of `address` (a TCP connection within `connect_timeout`).
///
/// # Errors
/// The address cannot be reached or opened; `stdio`, which is the flight computer's side.
pub fn open_client(
    address: &LinkAddress,
    connect_timeout: Duration,
) -> Result<Box<dyn Transport>, LinkError> {
    Ok(match address {
        LinkAddress::Udp(at) => {
            Box::new(Udp::connect(*at).map_err(io_error(format!("cannot open {address}")))?)
        }
        LinkAddress::Tcp(at) => Box::new(
            Tcp::connect(*at, connect_timeout)
                .map_err(io_error(format!("cannot connect to {address}")))?,
        ),
        LinkAddress::Stdio => {
            return Err(LinkError::Unsupported(
                "--hil stdio: the simulator prints its timeline on stdout; stdio is the flight computer's side (`dfmav fc --link stdio`), use --hil-spawn=stdio to run one on pipes".into(),
            ));
        }
        LinkAddress::Serial { path, baud } => open_serial(path, *baud)?,
    })
}
