//! The live view: the run served to the Foxglove app over the Foxglove WebSocket protocol,
//! through the SDK's server, with the same encoded messages the MCAP file gets. Built with the
//! `live` feature (on by default in the `dfmav` CLI).

use dfmav_sim::SimError;

use super::channels::Channel;

/// The default address of the live view.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";

/// Splits `HOST:PORT` (port 0: any free port).
///
/// # Errors
/// No port, or a port that is not a number.
pub fn parse_address(address: &str) -> Result<(String, u16), SimError> {
    let bad = || {
        SimError::Log(format!(
            "--live {address}: expected HOST:PORT, e.g. {DEFAULT_ADDRESS}"
        ))
    };
    let (host, port) = address.rsplit_once(':').ok_or_else(bad)?;
    let port = port.parse::<u16>().map_err(|_| bad())?;
    if host.is_empty() {
        return Err(bad());
    }
    Ok((host.trim_matches(['[', ']']).to_owned(), port))
}

#[cfg(feature = "live")]
mod server {
    use std::sync::Arc;

    use foxglove::{Context, PartialMetadata, RawChannel, WebSocketServer, WebSocketServerHandle};

    use super::{Channel, SimError, parse_address};

    /// A running live-view server and its channels.
    pub struct LiveServer {
        handle: WebSocketServerHandle,
        channels: Vec<Arc<RawChannel>>,
        // The server holds the context weakly: it lives as long as the server.
        _context: Arc<Context>,
    }

    impl LiveServer {
        /// Starts the server on `address` (`HOST:PORT`).
        ///
        /// # Errors
        /// A bad address, or the server cannot bind.
        pub fn start(address: &str, name: &str) -> Result<Self, SimError> {
            let (host, port) = parse_address(address)?;
            let context = Context::new();
            let mut channels = Vec::with_capacity(Channel::ALL.len());
            for channel in Channel::ALL {
                let raw = context
                    .channel_builder(channel.topic())
                    .message_encoding(channel.message_encoding())
                    .schema(channel.schema())
                    .build_raw()
                    .map_err(|e| SimError::Log(format!("live view: {e}")))?;
                channels.push(raw);
            }
            let handle = WebSocketServer::new()
                .name(format!("dfmav: {name}"))
                .context(&context)
                .bind(host, port)
                .start_blocking()
                .map_err(|e| {
                    SimError::Log(format!(
                        "live view: cannot start the server on {address}: {e}"
                    ))
                })?;
            Ok(Self {
                handle,
                channels,
                _context: context,
            })
        }

        /// The port it listens on.
        #[must_use]
        pub fn port(&self) -> u16 {
            self.handle.port()
        }

        /// Sends one encoded message to every subscribed client.
        pub fn send(&self, channel: Channel, nanos: u64, data: &[u8]) {
            if let Some(raw) = self.channels.get(channel.index()) {
                raw.log_with_meta(
                    data,
                    PartialMetadata {
                        log_time: Some(nanos),
                    },
                );
            }
        }

        /// Stops the server.
        pub fn stop(self) {
            let _ = self.handle.stop();
        }
    }
}

#[cfg(not(feature = "live"))]
mod server {
    use super::{Channel, SimError};

    /// The live view is not built in (the `live` feature is off).
    pub struct LiveServer(());

    impl LiveServer {
        /// Always fails: the crate was built without the `live` feature.
        ///
        /// # Errors
        /// Always.
        pub fn start(_address: &str, _name: &str) -> Result<Self, SimError> {
            Err(SimError::Log(
                "the live view needs the `live` feature of dfmav-sim (the dfmav CLI enables it by default)".into(),
            ))
        }

        /// The port it listens on.
        #[must_use]
        pub fn port(&self) -> u16 {
            0
        }

        /// Does nothing.
        pub fn send(&self, _channel: Channel, _nanos: u64, _data: &[u8]) {}

        /// Does nothing.
        pub fn stop(self) {}
    }
}

pub use server::LiveServer;
