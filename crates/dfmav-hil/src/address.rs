//! Link addresses as the CLI takes them.

use std::fmt;
use std::net::{SocketAddr, ToSocketAddrs as _};

/// Baud rate of a serial link without `@BAUD`.
pub const DEFAULT_BAUD: u32 = 115_200;

/// Where the link goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkAddress {
    /// Datagrams, one frame each.
    Udp(SocketAddr),
    /// A byte stream over TCP.
    Tcp(SocketAddr),
    /// This process's standard input and output (`dfmav fc`), or a child's pipes.
    Stdio,
    /// A serial port.
    Serial {
        /// The device, e.g. `/dev/ttyUSB0`.
        path: String,
        /// Bits per second.
        baud: u32,
    },
}

/// Why a link address was not understood.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "link `{address}`: {reason} (expected udp://HOST:PORT, tcp://HOST:PORT, stdio or serial:/dev/ttyX[@BAUD])"
)]
pub struct AddressError {
    /// What was given.
    pub address: String,
    /// What is wrong.
    pub reason: String,
}

impl LinkAddress {
    /// Parses `udp://HOST:PORT`, `tcp://HOST:PORT`, `stdio` or `serial:PATH[@BAUD]`.
    ///
    /// # Errors
    /// What is wrong with the address.
    ///
    /// # Example
    /// ```
    /// use dfmav_hil::LinkAddress;
    /// assert_eq!(
    ///     LinkAddress::parse("serial:/dev/ttyACM0@921600").unwrap(),
    ///     LinkAddress::Serial { path: "/dev/ttyACM0".into(), baud: 921_600 }
    /// );
    /// assert!(LinkAddress::parse("udp://127.0.0.1").is_err());
    /// ```
    pub fn parse(address: &str) -> Result<Self, AddressError> {
        let fail = |reason: &str| AddressError {
            address: address.to_owned(),
            reason: reason.to_owned(),
        };
        let socket = |rest: &str| -> Result<SocketAddr, AddressError> {
            rest.to_socket_addrs()
                .map_err(|e| fail(&format!("not HOST:PORT ({e})")))?
                .next()
                .ok_or_else(|| fail("the host has no address"))
        };
        if address == "stdio" {
            Ok(Self::Stdio)
        } else if let Some(rest) = address.strip_prefix("udp://") {
            socket(rest).map(Self::Udp)
        } else if let Some(rest) = address.strip_prefix("tcp://") {
            socket(rest).map(Self::Tcp)
        } else if let Some(rest) = address.strip_prefix("serial:") {
            let (path, baud) = match rest.rsplit_once('@') {
                Some((path, baud)) => (
                    path,
                    baud.parse::<u32>().ok().filter(|b| *b > 0).ok_or_else(|| {
                        fail(&format!("baud rate `{baud}` is not a positive integer"))
                    })?,
                ),
                None => (rest, DEFAULT_BAUD),
            };
            if path.is_empty() {
                return Err(fail("no device path"));
            }
            Ok(Self::Serial {
                path: path.to_owned(),
                baud,
            })
        } else {
            Err(fail("unknown kind of link"))
        }
    }
}

impl fmt::Display for LinkAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Udp(a) => write!(f, "udp://{a}"),
            Self::Tcp(a) => write!(f, "tcp://{a}"),
            Self::Stdio => f.write_str("stdio"),
            Self::Serial { path, baud } => write!(f, "serial:{path}@{baud}"),
        }
    }
}
