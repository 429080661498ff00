#![doc = include_str!("../README.md")]

pub mod address;
pub mod client;
pub mod firmware;
pub mod key;
mod open;
pub mod param;
pub mod qemu;
pub mod spawn;
pub mod transport;

pub use address::{AddressError, LinkAddress};
pub use client::{LinkClient, RetryPolicy};
pub use dfmav_sim::{LinkEvent, LinkEventKind, LinkFailure, LinkStats, RemoteComputer};
pub use key::read_key_file;
pub use open::{LISTENING, open_client, open_server};
pub use transport::Transport;

/// A command for `program` that the kernel kills (SIGKILL) when the thread that spawns it
/// dies, however it dies (SIGKILL included): the child is started through util-linux's
/// `setpriv --pdeathsig KILL` where that is installed (every Debian and most Linux systems),
/// which sets the parent-death signal and then executes `program` in the same process. Without
/// `setpriv` the command is plain, and the child's own idle timeout or the link's end stops it.
#[must_use]
pub fn dying_with_parent(program: &std::ffi::OsStr) -> std::process::Command {
    // A program that is not there is spawned plainly, so that spawning fails with "not found"
    // (through `setpriv` it would start and exit 127).
    match setpriv().filter(|_| exists(program)) {
        Some(setpriv) => {
            let mut command = std::process::Command::new(setpriv);
            command.args(["--pdeathsig", "KILL", "--"]).arg(program);
            command
        }
        None => std::process::Command::new(program),
    }
}

/// `setpriv` on the `PATH`, if any (Linux only).
fn setpriv() -> Option<std::path::PathBuf> {
    if !cfg!(target_os = "linux") {
        return None;
    }
    on_path(std::ffi::OsStr::new("setpriv"))
}

/// The file `name` names on the `PATH`.
fn on_path(name: &std::ffi::OsStr) -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|candidate| candidate.is_file())
}

/// Whether `program` names a file: a path (with a `/`) that is one, or a name on the `PATH`.
fn exists(program: &std::ffi::OsStr) -> bool {
    let path = std::path::Path::new(program);
    if path.components().count() > 1 {
        path.is_file()
    } else {
        on_path(program).is_some()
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
        "no answer to the handshake from the flight computer at {address} within {seconds} s (is `dfmav fc` running on that link{}?)",
        if *keyed { ", with this run's link key" } else { "" }
    )]
    NoAnswer {
        /// The link.
        address: String,
        /// How long the simulator waited.
        seconds: f64,
        /// Whether the run signs its link (a flight computer with another key, or none,
        /// stays silent).
        keyed: bool,
    },
    /// The flight computer refused the session.
    #[error("the flight computer refused the handshake: {0}")]
    Refused(String),
    /// A parameter request was refused: an unknown name, a value the validation refused, a
    /// flight in progress (`dfmav param`).
    #[error("{0}")]
    Param(String),
    /// The flight computer refused the configuration uploaded to it (the field and why).
    #[error("the flight computer refused this run's configuration: {0}")]
    UploadRefused(String),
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
    /// A link key file that cannot be used.
    #[error("{0}")]
    Key(String),
}
