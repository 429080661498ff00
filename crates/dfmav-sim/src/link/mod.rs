//! Hardware-in-the-loop over a real link (`docs/hil.md`): the flight computer in another
//! process or on a board, driven in lockstep through the `dfmav-link` protocol.
//!
//! - [`address`]: `udp://HOST:PORT`, `tcp://HOST:PORT`, `stdio`, `serial:/dev/ttyX[@BAUD]`.
//! - [`transport`]: those as byte transports with a receive timeout.
//! - [`client`]: the simulator's side (the initiator): handshake, lockstep, retries, counts.
//! - [`firmware`]: the flight computer's side as a desktop process (`dfmav fc`): the
//!   `dfmav-link` serving loop over a transport.

pub mod address;
pub mod client;
pub mod firmware;
pub mod transport;

pub use address::{AddressError, LinkAddress};
pub use client::{LinkClient, LinkEvent, LinkEventKind, LinkStats, RetryPolicy};
pub use transport::Transport;

/// Why a link run stopped before its end (a termination cause).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkFailure {
    /// The transport failed or closed (the flight computer's process ended, the port went
    /// away).
    Lost,
    /// No valid answer within the retry policy.
    Timeout,
}

impl LinkFailure {
    /// `link_lost` or `link_timeout`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Lost => "link_lost",
            Self::Timeout => "link_timeout",
        }
    }

    /// A one-line description.
    #[must_use]
    pub const fn describe(self) -> &'static str {
        match self {
            Self::Lost => "the link to the flight computer was lost",
            Self::Timeout => "the flight computer did not answer within the retry policy",
        }
    }
}

/// Errors that stop a link before a run starts (or a `dfmav fc` process).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// A transport could not be opened.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The error.
        source: std::io::Error,
    },
    /// The flight computer did not answer the handshake.
    #[error(
        "no answer to the handshake from the flight computer at {address} within {seconds} s (is `dfmav fc` running on that link?)"
    )]
    NoAnswer {
        /// The link.
        address: String,
        /// How long the simulator waited.
        seconds: f64,
    },
    /// The flight computer refused the session.
    #[error("the flight computer refused the handshake: {0}")]
    Refused(String),
    /// The flight computer speaks another protocol version.
    #[error(
        "the flight computer speaks link protocol version {theirs}, this simulator version {ours}: use the same dfmav release on both sides"
    )]
    Version {
        /// The flight computer's.
        theirs: u8,
        /// Ours.
        ours: u8,
    },
    /// The transport is not built into this binary.
    #[error("{0}")]
    Unsupported(String),
    /// The flight computer's configuration was rejected.
    #[error("configuration rejected by the flight computer: {0}")]
    Config(dfmav_control::ConfigError),
    /// Nothing arrived for too long (`dfmav fc --idle-timeout`).
    #[error("no frame from the simulator for {0} s")]
    Idle(f64),
}
