#![doc = include_str!("../README.md")]

pub mod address;
pub mod client;
pub mod firmware;
pub mod transport;

pub use address::{AddressError, LinkAddress};
pub use client::{LinkClient, RetryPolicy};
pub use dfmav_sim::{LinkEvent, LinkEventKind, LinkFailure, LinkStats, RemoteComputer};
pub use transport::Transport;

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
