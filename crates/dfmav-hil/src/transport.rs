//! Byte transports with a receive timeout: UDP datagrams, TCP, pipes (this process's standard
//! input and output, or a child's), serial ports.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::mpsc;
use std::time::Duration;

/// A bidirectional byte transport.
///
/// Contract: [`Transport::send`] sends one whole frame (one datagram for UDP);
/// [`Transport::receive`] waits at most `timeout` and returns `Ok(0)` when nothing came;
/// any `Err` means the link is gone (closed, refused, reset).
pub trait Transport: Send {
    /// Sends `bytes`, all of them.
    ///
    /// # Errors
    /// The link is gone.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Receives what arrived within `timeout` into `buffer` (a datagram, or a piece of the
    /// stream); `Ok(0)` when nothing did.
    ///
    /// # Errors
    /// The link is gone.
    fn receive(&mut self, buffer: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// Whether each [`Transport::receive`] returns one whole datagram (UDP): the serving loop
    /// then parses each on its own. Default `false` (a byte stream).
    fn is_datagram(&self) -> bool {
        false
    }
    /// Binds the transport to the peer of the last datagram received (`true`), or frees it
    /// (`false`): while bound, a datagram from any other address is dropped and counted
    /// ([`Transport::dropped`]). No-op for point-to-point transports.
    fn bind_to_peer(&mut self, _bound: bool) {}
    /// Datagrams dropped because they came from another peer than the bound one.
    fn dropped(&self) -> u64 {
        0
    }
}

/// The shortest timeout set on a socket (a zero timeout means "block forever" to the OS).
const MIN_TIMEOUT: Duration = Duration::from_micros(1);

fn timed_out(error: &io::Error) -> bool {
    matches!(
        error.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

/// UDP: one frame per datagram. The simulator's side is connected to the flight computer
/// (so an ICMP "port unreachable" after the flight computer's process ended is an error: the
/// link is lost, and the kernel delivers no datagram from anyone else); the flight computer's
/// side answers the sender of the last datagram until a session binds it to its simulator
/// ([`Transport::bind_to_peer`]), and then drops every datagram from any other address.
#[derive(Debug)]
pub struct Udp {
    socket: UdpSocket,
    connected: bool,
    peer: Option<SocketAddr>,
    bound: bool,
    dropped: u64,
    timeout: Option<Duration>,
}

impl Udp {
    /// The simulator's side: a socket on an ephemeral port, connected to `address`.
    ///
    /// # Errors
    /// The socket cannot be bound or connected.
    pub fn connect(address: SocketAddr) -> io::Result<Self> {
        let local: SocketAddr = if address.ip().is_loopback() {
            if address.is_ipv4() {
                ([127, 0, 0, 1], 0).into()
            } else {
                (std::net::Ipv6Addr::LOCALHOST, 0).into()
            }
        } else if address.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let socket = UdpSocket::bind(local)?;
        socket.connect(address)?;
        Ok(Self {
            socket,
            connected: true,
            peer: Some(address),
            bound: true,
            dropped: 0,
            timeout: None,
        })
    }

    /// The flight computer's side: a socket bound to `address` (port 0: a free one).
    ///
    /// # Errors
    /// The address cannot be bound.
    pub fn bind(address: SocketAddr) -> io::Result<Self> {
        Ok(Self {
            socket: UdpSocket::bind(address)?,
            connected: false,
            peer: None,
            bound: false,
            dropped: 0,
            timeout: None,
        })
    }

    /// The bound address (with the port chosen for port 0).
    ///
    /// # Errors
    /// The OS's.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }
}

impl Transport for Udp {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        if self.connected {
            self.socket.send(bytes)?;
        } else {
            let Some(peer) = self.peer else {
                return Err(io::Error::new(
                    io::ErrorKind::NotConnected,
                    "no datagram received yet: no peer to answer",
                ));
            };
            self.socket.send_to(bytes, peer)?;
        }
        Ok(())
    }

    fn receive(&mut self, buffer: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let timeout = timeout.max(MIN_TIMEOUT);
        if self.timeout != Some(timeout) {
            self.socket.set_read_timeout(Some(timeout))?;
            self.timeout = Some(timeout);
        }
        let result = if self.connected {
            self.socket.recv(buffer)
        } else {
            match self.socket.recv_from(buffer) {
                Ok((_, from)) if self.bound && self.peer != Some(from) => {
                    self.dropped += 1;
                    Ok(0)
                }
                Ok((n, from)) => {
                    self.peer = Some(from);
                    Ok(n)
                }
                Err(e) => Err(e),
            }
        };
        match result {
            Ok(n) => Ok(n),
            Err(e) if timed_out(&e) => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn is_datagram(&self) -> bool {
        true
    }

    fn bind_to_peer(&mut self, bound: bool) {
        if !self.connected {
            self.bound = bound && self.peer.is_some();
        }
    }

    fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// TCP: a byte stream (Nagle off: a frame goes out at once).
#[derive(Debug)]
pub struct Tcp {
    stream: TcpStream,
    timeout: Option<Duration>,
}

impl Tcp {
    /// The simulator's side: connects to `address`, waiting at most `timeout`.
    ///
    /// # Errors
    /// Nobody listens there.
    pub fn connect(address: SocketAddr, timeout: Duration) -> io::Result<Self> {
        Self::new(TcpStream::connect_timeout(
            &address,
            timeout.max(MIN_TIMEOUT),
        )?)
    }

    /// The flight computer's side: the first connection to `listener`.
    ///
    /// # Errors
    /// Accepting failed.
    pub fn accept(listener: &TcpListener) -> io::Result<Self> {
        Self::new(listener.accept()?.0)
    }

    /// Over a connected `stream` (blocking mode; Nagle is turned off here).
    ///
    /// # Errors
    /// The socket options cannot be set.
    pub fn new(stream: TcpStream) -> io::Result<Self> {
        stream.set_nonblocking(false)?;
        stream.set_nodelay(true)?;
        Ok(Self {
            stream,
            timeout: None,
        })
    }
}

impl Transport for Tcp {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.stream.write_all(bytes)
    }

    fn receive(&mut self, buffer: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let timeout = timeout.max(MIN_TIMEOUT);
        if self.timeout != Some(timeout) {
            self.stream.set_read_timeout(Some(timeout))?;
            self.timeout = Some(timeout);
        }
        match self.stream.read(buffer) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "the other side closed the connection",
            )),
            Ok(n) => Ok(n),
            Err(e) if timed_out(&e) => Ok(0),
            Err(e) => Err(e),
        }
    }
}

/// TCP, the flight computer's side: a listener and the one connection it serves at a time.
/// A connection that opens no session within [`SILENT_CLIENT`] is closed and the next one is
/// accepted, so a silent client cannot hold the only slot; once a session is open
/// ([`Transport::bind_to_peer`]) the connection is kept until it ends.
#[derive(Debug)]
pub struct TcpServer {
    listener: TcpListener,
    client: Option<(Tcp, std::time::Instant)>,
    bound: bool,
    dropped: u64,
}

/// How long a TCP client may stay connected without opening a session: 5 s.
pub const SILENT_CLIENT: Duration = Duration::from_secs(5);

/// How often an idle listener looks for a connection.
const ACCEPT_INTERVAL: Duration = Duration::from_millis(20);

impl TcpServer {
    /// Listens on `address` (port 0: a free one).
    ///
    /// # Errors
    /// The address cannot be bound.
    pub fn bind(address: SocketAddr) -> io::Result<Self> {
        let listener = TcpListener::bind(address)?;
        listener.set_nonblocking(true)?;
        Ok(Self {
            listener,
            client: None,
            bound: false,
            dropped: 0,
        })
    }

    /// The bound address (with the port chosen for port 0).
    ///
    /// # Errors
    /// The OS's.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }
}

impl Transport for TcpServer {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        match &mut self.client {
            Some((client, _)) => client.send(bytes),
            None => Err(io::Error::new(
                io::ErrorKind::NotConnected,
                "no simulator is connected",
            )),
        }
    }

    fn receive(&mut self, buffer: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if !self.bound
            && self
                .client
                .as_ref()
                .is_some_and(|(_, since)| since.elapsed() > SILENT_CLIENT)
        {
            // Silent for too long: the slot goes to the next connection.
            self.client = None;
            self.dropped += 1;
        }
        let Some((client, _)) = &mut self.client else {
            match self.listener.accept() {
                Ok((stream, _)) => {
                    self.client = Some((Tcp::new(stream)?, std::time::Instant::now()));
                }
                Err(e) if timed_out(&e) => std::thread::sleep(timeout.min(ACCEPT_INTERVAL)),
                Err(e) => return Err(e),
            }
            return Ok(0);
        };
        match client.receive(buffer, timeout) {
            // A client gone before it opened a session frees the slot; one gone during its
            // session is a lost link.
            Err(e) if !self.bound && e.kind() == io::ErrorKind::UnexpectedEof => {
                self.client = None;
                Ok(0)
            }
            other => other,
        }
    }

    fn bind_to_peer(&mut self, bound: bool) {
        self.bound = bound && self.client.is_some();
    }

    fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// A pair of pipes: a writer, and a reader drained by a thread so that receiving can time
/// out. This process's standard input and output (`dfmav fc --link stdio`), or a child's.
pub struct Pipe {
    writer: Box<dyn Write + Send>,
    chunks: mpsc::Receiver<io::Result<Vec<u8>>>,
    pending: Vec<u8>,
    closed: bool,
}

impl std::fmt::Debug for Pipe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipe")
            .field("pending", &self.pending.len())
            .finish_non_exhaustive()
    }
}

impl Pipe {
    /// Over `reader` and `writer`.
    ///
    /// # Errors
    /// The reader thread cannot be started.
    pub fn new(
        mut reader: Box<dyn Read + Send>,
        writer: Box<dyn Write + Send>,
    ) -> io::Result<Self> {
        let (sender, chunks) = mpsc::sync_channel(64);
        std::thread::Builder::new()
            .name("dfmav-link-pipe".into())
            .spawn(move || {
                let mut buffer = [0_u8; 4096];
                loop {
                    match reader.read(&mut buffer) {
                        Ok(0) => {
                            let _ = sender.send(Err(io::Error::new(
                                io::ErrorKind::UnexpectedEof,
                                "the other side closed the pipe",
                            )));
                            return;
                        }
                        Ok(n) => {
                            if sender.send(Ok(buffer[..n].to_vec())).is_err() {
                                return;
                            }
                        }
                        Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                        Err(e) => {
                            let _ = sender.send(Err(e));
                            return;
                        }
                    }
                }
            })?;
        Ok(Self {
            writer,
            chunks,
            pending: Vec::new(),
            closed: false,
        })
    }

    /// This process's standard input and output.
    ///
    /// # Errors
    /// As [`Pipe::new`].
    pub fn stdio() -> io::Result<Self> {
        Self::new(Box::new(io::stdin()), Box::new(io::stdout()))
    }
}

impl Transport for Pipe {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.writer.write_all(bytes)?;
        self.writer.flush()
    }

    fn receive(&mut self, buffer: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if self.pending.is_empty() {
            if self.closed {
                return Err(io::Error::new(
                    io::ErrorKind::UnexpectedEof,
                    "the other side closed the pipe",
                ));
            }
            match self.chunks.recv_timeout(timeout) {
                Ok(Ok(chunk)) => self.pending = chunk,
                Ok(Err(e)) => {
                    self.closed = true;
                    return Err(e);
                }
                Err(mpsc::RecvTimeoutError::Timeout) => return Ok(0),
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    self.closed = true;
                    return Err(io::Error::new(
                        io::ErrorKind::UnexpectedEof,
                        "the pipe's reader stopped",
                    ));
                }
            }
        }
        let n = self.pending.len().min(buffer.len());
        buffer[..n].copy_from_slice(&self.pending[..n]);
        self.pending.drain(..n);
        Ok(n)
    }
}

/// A serial port (8N1, no flow control), e.g. a board's UART through a USB adapter.
pub struct Serial {
    port: Box<dyn serialport::SerialPort>,
    timeout: Option<Duration>,
}

impl std::fmt::Debug for Serial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Serial")
            .field("port", &self.port.name())
            .finish_non_exhaustive()
    }
}

/// Opens `path` at `baud` bits per second.
///
/// # Errors
/// [`super::LinkError::Io`] naming the port when it cannot be opened.
pub fn open_serial(path: &str, baud: u32) -> Result<Box<dyn Transport>, super::LinkError> {
    let port = serialport::new(path, baud)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(Duration::from_millis(10))
        .open()
        .map_err(|e| super::LinkError::Io {
            context: format!("cannot open serial port {path} at {baud} baud"),
            source: e.into(),
        })?;
    Ok(Box::new(Serial {
        port,
        timeout: None,
    }))
}

impl Transport for Serial {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)?;
        self.port.flush()
    }

    fn receive(&mut self, buffer: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let timeout = timeout.max(Duration::from_millis(1));
        if self.timeout != Some(timeout) {
            self.port.set_timeout(timeout)?;
            self.timeout = Some(timeout);
        }
        match self.port.read(buffer) {
            Ok(n) => Ok(n),
            Err(e) if timed_out(&e) => Ok(0),
            Err(e) => Err(e),
        }
    }
}
