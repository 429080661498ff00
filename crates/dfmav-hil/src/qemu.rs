//! `dfmav run --hil-spawn=qemu`: the firmware's flight image (`firmware/`, the
//! `dfmav-firmware-link` binary) booted in `qemu-system-arm -M mps2-an386`, its UART0 on a
//! loopback TCP connection to this process (`docs/firmware.md`, "Flight mode");
//! `--hil-spawn=qemu-semihosting`: the same image with the link on two FIFOs it reads and
//! writes through semihosting instead (emulator only, about 50 times faster);
//! `--hil-spawn=qemu-stm32`: the STM32F405 image (the firmware's `stm32f405` feature) booted
//! in `-M netduinoplus2`, its USART1 on the loopback connection.

use std::fs::OpenOptions;
use std::net::{SocketAddr, TcpListener};
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::Transport;
use crate::transport::{Pipe, Tcp};

/// The flight image's file name, in the firmware's target directory.
pub const IMAGE_NAME: &str = "dfmav-firmware-link";

/// The emulated board a flight image is built for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Board {
    /// ARM's AN386 on the MPS2 (Cortex-M4F, the CMSDK UART0): `-M mps2-an386`.
    Mps2An386,
    /// An STM32F405 (USART1, on the vendor's PAC): `-M netduinoplus2`.
    Netduinoplus2,
}

impl Board {
    /// QEMU's machine name.
    #[must_use]
    pub const fn machine(self) -> &'static str {
        match self {
            Self::Mps2An386 => "mps2-an386",
            Self::Netduinoplus2 => "netduinoplus2",
        }
    }

    /// The serial port the link is on (QEMU's first `-serial`).
    #[must_use]
    pub const fn uart(self) -> &'static str {
        match self {
            Self::Mps2An386 => "UART0",
            Self::Netduinoplus2 => "USART1",
        }
    }

    /// Where `scripts/firmware-bench.sh` builds its image, below a Cargo target directory.
    const fn image_in_target(self) -> &'static str {
        match self {
            Self::Mps2An386 => "firmware/thumbv7em-none-eabihf/release/dfmav-firmware-link",
            Self::Netduinoplus2 => {
                "firmware-stm32/thumbv7em-none-eabihf/release/dfmav-firmware-link"
            }
        }
    }

    /// The environment variable naming its image (overrides the search).
    #[must_use]
    pub const fn image_variable(self) -> &'static str {
        match self {
            Self::Mps2An386 => IMAGE_VARIABLE,
            Self::Netduinoplus2 => "DFMAV_FIRMWARE_STM32",
        }
    }

    /// The `--hil-spawn` kind that boots it over its UART.
    const fn spawn_kind(self) -> &'static str {
        match self {
            Self::Mps2An386 => "qemu",
            Self::Netduinoplus2 => "qemu-stm32",
        }
    }
}

/// The environment variable naming the `mps2-an386` image (overrides the search;
/// [`Board::image_variable`] names each board's).
pub const IMAGE_VARIABLE: &str = "DFMAV_FIRMWARE";

/// The environment variable naming the emulator (default `qemu-system-arm` on the `PATH`).
pub const QEMU_VARIABLE: &str = "DFMAV_QEMU";

/// The environment variable with extra QEMU arguments, split at whitespace (for example
/// `-icount shift=0`, to read instruction counts from the firmware's SysTick figures).
pub const QEMU_ARGS_VARIABLE: &str = "DFMAV_QEMU_ARGS";

/// The answer timeout of a QEMU link unless `--hil-timeout` says otherwise: the emulator
/// translates code on first use and shares the machine with the simulator, so an answer
/// can take tens of milliseconds where a loopback `dfmav fc` takes microseconds.
pub const ANSWER_TIMEOUT: Duration = Duration::from_millis(500);

/// What to do when the emulator or the image is missing.
const SETUP_HINT: &str = "run scripts/firmware-setup.sh (the target, QEMU, binutils), then scripts/firmware-bench.sh (builds the image)";

/// The flight image of `board`: its variable ([`Board::image_variable`]), else the firmware
/// target directory below `$CARGO_TARGET_DIR`, else below the target directory this program
/// was built in (it runs from `target/debug` or `target/release`).
///
/// # Errors
/// Where it looked, and how to build it.
pub fn image(board: Board) -> Result<PathBuf, String> {
    let (variable, kind) = (board.image_variable(), board.spawn_kind());
    if let Some(path) = std::env::var_os(variable) {
        let path = PathBuf::from(path);
        return if path.is_file() {
            Ok(path)
        } else {
            Err(format!(
                "--hil-spawn={kind}: {variable}={} is not a file",
                path.display()
            ))
        };
    }
    let mut candidates = Vec::new();
    if let Some(target) = std::env::var_os("CARGO_TARGET_DIR") {
        candidates.push(Path::new(&target).join(board.image_in_target()));
    }
    if let Some(target) = std::env::current_exe()
        .ok()
        .and_then(|exe| Some(exe.parent()?.parent()?.to_path_buf()))
    {
        candidates.push(target.join(board.image_in_target()));
    }
    if let Some(found) = candidates.iter().find(|path| path.is_file()) {
        return Ok(found.clone());
    }
    let looked: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
    Err(format!(
        "--hil-spawn={kind}: the firmware image {IMAGE_NAME} for {} was not found (looked for {}): {SETUP_HINT}, or set {variable} to the image",
        board.machine(),
        looked.join(", ")
    ))
}

/// How the firmware and this process talk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QemuLink {
    /// The board's UART (the CMSDK UART0 model, the STM32's USART1) on a loopback TCP
    /// connection: the flight path, the same bytes a board's UART carries. QEMU 7.2 moves one
    /// received byte per main-loop pass.
    Uart(Board),
    /// Two FIFOs the firmware reads and writes with semihosting calls: no UART model, whole
    /// frames per call. Emulator only (a board has no semihosting host).
    Semihosting,
}

/// The QEMU command line for `image`: UART0 connected to `uart` (QEMU is the TCP client), or
/// for [`QemuLink::Semihosting`] (`uart` `None`) no serial port and `-append link=semihosting`,
/// which the firmware reads with `SYS_GET_CMDLINE`.
///
/// `nodelay=on` matters: with Nagle's algorithm and delayed ACKs each small frame waits about
/// 45 ms. Semihosting carries the firmware's diagnostics (QEMU's standard error) and its exit.
#[must_use]
pub fn command(qemu: &Path, image: &Path, board: Board, uart: Option<SocketAddr>) -> Command {
    // QEMU dies with this process (even a SIGKILLed one), never left spinning.
    let mut command = crate::dying_with_parent(qemu.as_os_str());
    command
        .args([
            "-M",
            board.machine(),
            "-display",
            "none",
            "-monitor",
            "none",
        ])
        .arg("-serial");
    match uart {
        Some(uart) => command.arg(format!("tcp:{uart},nodelay=on")),
        None => command.args(["null", "-append", "link=semihosting"]),
    };
    command
        .args(["-semihosting-config", "enable=on,target=native"])
        .arg("-kernel")
        .arg(image);
    if let Some(extra) = std::env::var_os(QEMU_ARGS_VARIABLE) {
        command.args(extra.to_string_lossy().split_whitespace());
    }
    command
}

/// A booted emulator and the link to its firmware.
pub struct Booted {
    /// QEMU (its standard error piped, for the caller to forward).
    pub child: Child,
    /// The link, ready for the handshake.
    pub transport: Box<dyn Transport>,
    /// The UART's loopback address (`None` for the semihosting pipes).
    pub uart: Option<SocketAddr>,
    /// A directory to remove once QEMU is gone (the FIFOs).
    pub scratch: Option<PathBuf>,
}

fn qemu_program() -> PathBuf {
    std::env::var_os(QEMU_VARIABLE).map_or_else(|| PathBuf::from("qemu-system-arm"), PathBuf::from)
}

fn start(mut command: Command, qemu: &Path) -> Result<Child, String> {
    command
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                format!(
                    "--hil-spawn=qemu: {} not found: {SETUP_HINT}",
                    qemu.display()
                )
            } else {
                format!("--hil-spawn=qemu: cannot start {}: {e}", qemu.display())
            }
        })
}

/// Boots the flight image in QEMU over `link`, within `timeout`. QEMU runs in its own process
/// group, so a Ctrl-C at the terminal stops the run (which then says `Bye`, and the firmware
/// ends the emulation) rather than killing the emulator mid-frame.
///
/// # Errors
/// A message naming what is missing or failed.
///
/// QEMU runs in a fresh directory of its own. With a `key_file`, the key goes to `link.key`
/// (mode 600) there, where the firmware reads it through semihosting at boot: the
/// emulator's stand-in for a key provisioned in a board's flash.
pub fn boot(link: QemuLink, timeout: Duration, key_file: Option<&Path>) -> Result<Booted, String> {
    match link {
        QemuLink::Uart(board) => {
            // A fresh working directory either way: the firmware takes a `link.key` it finds
            // there, so it must not be whatever directory the user runs in.
            let kind = board.spawn_kind();
            let scratch = scratch_dir().map_err(|e| format!("--hil-spawn={kind}: {e}"))?;
            let booted = match key_file {
                Some(key_file) => {
                    provision(&scratch, key_file).map_err(|e| format!("--hil-spawn={kind}: {e}"))
                }
                None => Ok(()),
            }
            .and_then(|()| boot_uart(board, timeout, &scratch));
            match booted {
                Ok((child, tcp, uart)) => Ok(Booted {
                    child,
                    transport: Box::new(tcp),
                    uart: Some(uart),
                    scratch: Some(scratch),
                }),
                Err(e) => {
                    let _ = std::fs::remove_dir_all(&scratch);
                    Err(e)
                }
            }
        }
        QemuLink::Semihosting => boot_semihosting(key_file),
    }
}

/// A fresh private directory for QEMU's working directory.
fn scratch_dir() -> std::io::Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt as _;
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let scratch = std::env::temp_dir().join(format!("dfmav-qemu-{}-{nanos}", std::process::id()));
    std::fs::DirBuilder::new().mode(0o700).create(&scratch)?;
    Ok(scratch)
}

/// Copies the key file (already checked by `dfmav_hil::read_key_file`) to `scratch/link.key`.
fn provision(scratch: &Path, key_file: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::OpenOptionsExt as _;
    let key = std::fs::read(key_file)?;
    let mut file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(scratch.join("link.key"))?;
    std::io::Write::write_all(&mut file, &key)
}

/// The semihosting pipes: `link.in` and `link.out`, FIFOs in a fresh directory that is QEMU's
/// working directory. This side opens both read-write, which on Linux never blocks (fifo(7)),
/// so neither side waits for the other to open; the handshake's retries cover the boot. A
/// consequence: this side never sees the end of `link.out`, so an emulator that dies mid-run
/// ends the run `link_timeout` (after the retry policy) rather than `link_lost`. The firmware
/// does see the end of `link.in` when this process exits, however it exits, and stops.
fn boot_semihosting(key_file: Option<&Path>) -> Result<Booted, String> {
    let image = image(Board::Mps2An386)?;
    let qemu = qemu_program();
    let fail = |e: std::io::Error| format!("--hil-spawn=qemu-semihosting: {e}");
    let scratch = scratch_dir().map_err(fail)?;
    let opened = (|| {
        if let Some(key_file) = key_file {
            provision(&scratch, key_file).map_err(fail)?;
        }
        for name in ["link.in", "link.out"] {
            let status = Command::new("mkfifo")
                .arg("-m")
                .arg("600")
                .arg(scratch.join(name))
                .status()
                .map_err(|e| format!("--hil-spawn=qemu-semihosting: cannot run mkfifo: {e}"))?;
            if !status.success() {
                return Err(format!(
                    "--hil-spawn=qemu-semihosting: mkfifo failed ({status})"
                ));
            }
        }
        let both = OpenOptions::new().read(true).write(true).clone();
        let to_firmware = both.open(scratch.join("link.in")).map_err(fail)?;
        let from_firmware = both.open(scratch.join("link.out")).map_err(fail)?;
        let pipe = Pipe::new(Box::new(from_firmware), Box::new(to_firmware)).map_err(fail)?;
        let mut command = command(&qemu, &image, Board::Mps2An386, None);
        command.current_dir(&scratch);
        let child = start(command, &qemu)?;
        Ok((child, pipe))
    })();
    match opened {
        Ok((child, pipe)) => Ok(Booted {
            child,
            transport: Box::new(pipe),
            uart: None,
            scratch: Some(scratch),
        }),
        Err(e) => {
            let _ = std::fs::remove_dir_all(&scratch);
            Err(e)
        }
    }
}

/// Boots QEMU with UART0 connected to a listener on a free loopback port and accepts its
/// connection within `timeout`.
fn boot_uart(
    board: Board,
    timeout: Duration,
    working_dir: &Path,
) -> Result<(Child, Tcp, SocketAddr), String> {
    let image = image(board)?;
    let kind = board.spawn_kind();
    let uart_name = board.uart();
    let qemu = qemu_program();
    let listener = TcpListener::bind(("127.0.0.1", 0))
        .map_err(|e| format!("--hil-spawn={kind}: cannot listen on loopback: {e}"))?;
    let local = listener
        .local_addr()
        .map_err(|e| format!("--hil-spawn={kind}: cannot listen on loopback: {e}"))?;
    listener
        .set_nonblocking(true)
        .map_err(|e| format!("--hil-spawn={kind}: {e}"))?;
    let mut command = command(&qemu, &image, board, Some(local));
    command.current_dir(working_dir);
    let mut child = start(command, &qemu)?;
    let start = Instant::now();
    loop {
        match listener.accept() {
            Ok((stream, _)) => {
                let tcp = Tcp::new(stream).map_err(|e| format!("--hil-spawn={kind}: {e}"))?;
                return Ok((child, tcp, local));
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "--hil-spawn={kind}: accepting QEMU's {uart_name}: {e}"
                ));
            }
        }
        if let Ok(Some(status)) = child.try_wait() {
            return Err(format!(
                "--hil-spawn={kind}: {} exited ({status}) before connecting its {uart_name} (its messages are above)",
                qemu.display()
            ));
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "--hil-spawn={kind}: QEMU did not connect its {uart_name} within {} s",
                timeout.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
