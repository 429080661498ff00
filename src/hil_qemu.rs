//! `dfmav run --hil-spawn=qemu`: the firmware's flight image (`firmware/`, the
//! `dfmav-firmware-link` binary) booted in `qemu-system-arm -M mps2-an386`, its UART0 on a
//! loopback TCP connection to this process (`docs/firmware.md`, "Flight mode").

use std::net::{SocketAddr, TcpListener};
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use dfmav_sim::link::transport::Tcp;

/// The flight image's file name, in the firmware's target directory.
pub const IMAGE_NAME: &str = "dfmav-firmware-link";

/// Where `scripts/firmware-bench.sh` builds the image, below a Cargo target directory.
const IMAGE_IN_TARGET: &str = "firmware/thumbv7em-none-eabihf/release/dfmav-firmware-link";

/// The environment variable naming the image (overrides the search).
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

/// The flight image: `$DFMAV_FIRMWARE`, else the firmware target directory below
/// `$CARGO_TARGET_DIR`, else below the target directory this program was built in (it runs
/// from `target/debug` or `target/release`).
///
/// # Errors
/// Where it looked, and how to build it.
pub fn image() -> Result<PathBuf, String> {
    if let Some(path) = std::env::var_os(IMAGE_VARIABLE) {
        let path = PathBuf::from(path);
        return if path.is_file() {
            Ok(path)
        } else {
            Err(format!(
                "--hil-spawn=qemu: {IMAGE_VARIABLE}={} is not a file",
                path.display()
            ))
        };
    }
    let mut candidates = Vec::new();
    if let Some(target) = std::env::var_os("CARGO_TARGET_DIR") {
        candidates.push(Path::new(&target).join(IMAGE_IN_TARGET));
    }
    if let Some(target) = std::env::current_exe()
        .ok()
        .and_then(|exe| Some(exe.parent()?.parent()?.to_path_buf()))
    {
        candidates.push(target.join(IMAGE_IN_TARGET));
    }
    if let Some(found) = candidates.iter().find(|path| path.is_file()) {
        return Ok(found.clone());
    }
    let looked: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
    Err(format!(
        "--hil-spawn=qemu: the firmware image {IMAGE_NAME} was not found (looked for {}): {SETUP_HINT}, or set {IMAGE_VARIABLE} to the image",
        looked.join(", ")
    ))
}

/// The QEMU command line for `image` with UART0 connected to `uart` (QEMU is the TCP client).
///
/// `nodelay=on` matters: with Nagle's algorithm and delayed ACKs each small frame waits about
/// 45 ms. Semihosting carries the firmware's diagnostics (QEMU's standard error) and its exit.
#[must_use]
pub fn command(qemu: &Path, image: &Path, uart: SocketAddr) -> Command {
    let mut command = Command::new(qemu);
    command
        .args(["-M", "mps2-an386", "-display", "none", "-monitor", "none"])
        .arg("-serial")
        .arg(format!("tcp:{uart},nodelay=on"))
        .args(["-semihosting-config", "enable=on,target=native"])
        .arg("-kernel")
        .arg(image);
    if let Some(extra) = std::env::var_os(QEMU_ARGS_VARIABLE) {
        command.args(extra.to_string_lossy().split_whitespace());
    }
    command
}

/// Boots the flight image in QEMU and accepts its UART's connection, within `timeout`.
/// QEMU runs in its own process group, so a Ctrl-C at the terminal stops the run (which then
/// says `Bye`, and the firmware ends the emulation) rather than killing the emulator mid-frame.
///
/// # Errors
/// A message naming what is missing or failed.
pub fn boot(timeout: Duration) -> Result<(Child, Tcp, SocketAddr), String> {
    let image = image()?;
    let qemu = std::env::var_os(QEMU_VARIABLE)
        .map_or_else(|| PathBuf::from("qemu-system-arm"), PathBuf::from);
    let listener = TcpListener::bind(("127.0.0.1", 0))
        .map_err(|e| format!("--hil-spawn=qemu: cannot listen on loopback: {e}"))?;
    let local = listener
        .local_addr()
        .map_err(|e| format!("--hil-spawn=qemu: cannot listen on loopback: {e}"))?;
    listener
        .set_nonblocking(true)
        .map_err(|e| format!("--hil-spawn=qemu: {e}"))?;
    let mut child = command(&qemu, &image, local)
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
        })?;
    let start = Instant::now();
    loop {
        match listener.accept() {
            Ok((stream, _)) => {
                let tcp = Tcp::new(stream).map_err(|e| format!("--hil-spawn=qemu: {e}"))?;
                return Ok((child, tcp, local));
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("--hil-spawn=qemu: accepting QEMU's UART: {e}"));
            }
        }
        if let Ok(Some(status)) = child.try_wait() {
            return Err(format!(
                "--hil-spawn=qemu: {} exited ({status}) before connecting its UART (its messages are above)",
                qemu.display()
            ));
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "--hil-spawn=qemu: QEMU did not connect its UART within {} s",
                timeout.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
