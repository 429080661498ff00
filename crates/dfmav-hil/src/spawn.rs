//! Starting a flight computer for a run (`dfmav run --hil-spawn`): `dfmav fc` on a free
//! loopback port or on pipes, or the firmware's flight image in QEMU ([`crate::qemu`]), and
//! reaping it when the run is over. The child dies with this process
//! ([`crate::dying_with_parent`]).

use std::io::{BufRead as _, BufReader, Write as _};
use std::path::Path;
use std::process::{Child, ChildStderr, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::qemu::{Board, QemuLink};
use crate::transport::Pipe;
use crate::{LISTENING, LinkAddress, Transport};

/// How long `--hil-spawn` waits for the child to listen.
const SPAWN_TIMEOUT: Duration = Duration::from_secs(20);

/// How long a spawned child has to exit after the run before it is killed.
const REAP_TIMEOUT: Duration = Duration::from_secs(2);
/// How long the reaper waits for the child's last stderr lines once it is gone.
const FORWARD_TIMEOUT: Duration = Duration::from_secs(2);

/// A spawned idle `dfmav fc` exits after this long without a frame (so a simulator that dies
/// without saying `Bye` leaves nothing behind).
const SPAWN_IDLE_SECONDS: &str = "30";

/// A spawned `dfmav fc`, or QEMU running the firmware: reaped (waited for, killed if it
/// lingers) when dropped.
pub struct FcChild {
    child: Child,
    /// Removed once the child is gone (QEMU's FIFOs).
    scratch: Option<std::path::PathBuf>,
    /// The thread copying the child's stderr to ours: joined (bounded) once the child is gone,
    /// so that its last lines (the session report) are printed before we exit.
    forwarder: Option<std::thread::JoinHandle<()>>,
}

impl Drop for FcChild {
    fn drop(&mut self) {
        let start = Instant::now();
        let mut exited = false;
        while start.elapsed() < REAP_TIMEOUT {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                exited = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if !exited {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        // The pipe ends when the child does (and any process it left holding it); wait for the
        // copy, but not forever.
        if let Some(forwarder) = self.forwarder.take() {
            let start = Instant::now();
            while !forwarder.is_finished() && start.elapsed() < FORWARD_TIMEOUT {
                std::thread::sleep(Duration::from_millis(2));
            }
            if forwarder.is_finished() {
                let _ = forwarder.join();
            }
        }
        if let Some(scratch) = self.scratch.take() {
            let _ = std::fs::remove_dir_all(scratch);
        }
    }
}

impl FcChild {
    /// The child's process id.
    #[must_use]
    pub fn id(&self) -> u32 {
        self.child.id()
    }
}

/// Copies the child's stderr to ours (its lines start `dfmav fc:`); sends the address of the
/// `listening` line, if any, on `listening`.
fn forward_stderr(
    stderr: ChildStderr,
    listening: mpsc::Sender<String>,
) -> Option<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("dfmav-fc-stderr".into())
        .spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { return };
                if let Some(address) = line.strip_prefix(LISTENING) {
                    let _ = listening.send(address.to_owned());
                } else {
                    let _ = writeln!(std::io::stderr(), "{line}");
                }
            }
        })
        .ok()
}

/// A started flight computer: the process, its link, and the transport already open to it
/// (pipes, QEMU's UART connection) if any.
pub struct Spawned {
    /// The child, reaped when dropped.
    pub child: FcChild,
    /// Its link.
    pub address: LinkAddress,
    /// The transport already open to it (pipes, QEMU's UART connection), if any.
    pub transport: Option<Box<dyn Transport>>,
    /// The link's name in the summary, if not the address's.
    pub label: Option<String>,
}

/// What `--hil-spawn=KIND` takes.
pub const SPAWN_KINDS: [&str; 6] = [
    "udp",
    "tcp",
    "stdio",
    "qemu",
    "qemu-semihosting",
    "qemu-stm32",
];

/// Starts `program fc` (the `dfmav` binary: the CLI passes its own path) for the scenario at
/// `scenario_path` with the overrides `set` and the link key file `key_file`, on a free
/// loopback port (`kind` `udp`, `tcp`) or on its pipes (`stdio`), and waits until it listens;
/// or boots the firmware in QEMU (`qemu`, `qemu-semihosting`). Returns the link to it.
///
/// # Errors
/// An unknown kind, or a child that cannot be started or does not listen in time.
pub fn spawn(
    program: &Path,
    scenario_path: &Path,
    set: &[String],
    kind: &str,
    key_file: Option<&Path>,
) -> Result<Spawned, String> {
    let link = match kind {
        "udp" => "udp://127.0.0.1:0",
        "tcp" => "tcp://127.0.0.1:0",
        "stdio" => "stdio",
        "qemu" => return spawn_qemu(QemuLink::Uart(Board::Mps2An386), key_file),
        "qemu-semihosting" => return spawn_qemu(QemuLink::Semihosting, key_file),
        "qemu-stm32" => return spawn_qemu(QemuLink::Uart(Board::Netduinoplus2), key_file),
        other => {
            return Err(format!(
                "--hil-spawn={other}: expected udp, tcp, stdio, qemu, qemu-semihosting or qemu-stm32"
            ));
        }
    };
    // The child dies with this process (even a SIGKILLed one).
    let mut command = crate::dying_with_parent(program.as_os_str());
    command
        .arg("fc")
        .arg(scenario_path)
        .args(["--link", link, "--idle-timeout", SPAWN_IDLE_SECONDS])
        .stderr(Stdio::piped());
    for s in set {
        command.arg("--set").arg(s);
    }
    if let Some(key_file) = key_file {
        command.arg("--key-file").arg(key_file);
    }
    if kind == "stdio" {
        command.stdin(Stdio::piped()).stdout(Stdio::piped());
    } else {
        command.stdin(Stdio::null()).stdout(Stdio::null());
    }
    let mut child = command
        .spawn()
        .map_err(|e| format!("cannot spawn `dfmav fc`: {e}"))?;
    let (sender, listening) = mpsc::channel();
    let forwarder = child
        .stderr
        .take()
        .and_then(|stderr| forward_stderr(stderr, sender));
    let pipes = (child.stdout.take(), child.stdin.take());
    let child = FcChild {
        child,
        scratch: None,
        forwarder,
    };
    if let (Some(stdout), Some(stdin)) = pipes {
        let pipe = Pipe::new(Box::new(stdout), Box::new(stdin))
            .map_err(|e| format!("cannot read the child's pipe: {e}"))?;
        return Ok(Spawned {
            child,
            address: LinkAddress::Stdio,
            transport: Some(Box::new(pipe)),
            label: None,
        });
    }
    let address = listening.recv_timeout(SPAWN_TIMEOUT).map_err(|_| {
        format!(
            "the spawned `dfmav fc` did not listen within {} s",
            SPAWN_TIMEOUT.as_secs()
        )
    })?;
    let address = LinkAddress::parse(&address).map_err(|e| e.to_string())?;
    Ok(Spawned {
        child,
        address,
        transport: None,
        label: None,
    })
}

/// Boots the firmware's flight image in QEMU ([`crate::qemu`]), its link on UART0 over a
/// loopback TCP connection or on the semihosting pipes; the emulator's messages (and the
/// firmware's, through semihosting) go to our stderr.
fn spawn_qemu(link: QemuLink, key_file: Option<&Path>) -> Result<Spawned, String> {
    let mut booted = crate::qemu::boot(link, SPAWN_TIMEOUT, key_file)?;
    let forwarder = booted
        .child
        .stderr
        .take()
        .and_then(|stderr| forward_stderr(stderr, mpsc::channel().0));
    Ok(Spawned {
        child: FcChild {
            child: booted.child,
            scratch: booted.scratch,
            forwarder,
        },
        label: Some(match (link, booted.uart) {
            (QemuLink::Uart(board), Some(uart)) => {
                format!(
                    "qemu {} {} over tcp://{uart}",
                    board.machine(),
                    board.uart()
                )
            }
            _ => "qemu mps2-an386 semihosting pipes".to_owned(),
        }),
        address: booted.uart.map_or(LinkAddress::Stdio, LinkAddress::Tcp),
        transport: Some(booted.transport),
    })
}
