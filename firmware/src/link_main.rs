//! The flight computer as Cortex-M4F firmware, for QEMU's `mps2-an386` or `netduinoplus2`, in its flight mode:
//! the HIL link's serving loop on UART0 (`flight`), in lockstep with the simulator
//! (`dfmav run SCENARIO --hil-spawn=qemu`, `docs/firmware.md`).
//!
//! UART0 carries nothing but link frames (with `-append link=semihosting` the emulator-only
//! semihosting pipes, `semihosting::HostPipes`, carry them instead). Diagnostics go to the
//! emulator's console through semihosting, which also ends the emulation: with success after
//! the simulator's `Bye`, with failure when the link stays silent for `flight::IDLE_SECONDS`
//! or its pipes close.

#![no_std]
#![no_main]
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use core::mem::MaybeUninit;
use cortex_m_rt::entry;
use dfmav_firmware::board::TickTimer as _;
use dfmav_firmware::flight::{self, Ending, LinkServer, UartIo};
use dfmav_firmware::semihosting::{HostFile, HostPipes, Mode, PipeClosed};
use dfmav_firmware::{semihosting, stack, target};

use dfmav_link::{ByteIo, LinkKey, Poll};

/// Never reached: `scripts/firmware-bench.sh` checks that the image has no panic path (see
/// the bench binary's handler).
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    semihosting::exit(false)
}

/// The link the firmware serves on: UART0, or the emulator-only semihosting pipes. One type
/// for both, so that the serving loop is instantiated once (flash).
enum Link<'a> {
    Uart(UartIo<'a, target::Uart>),
    Pipes(HostPipes),
}

impl ByteIo for Link<'_> {
    type Error = PipeClosed;

    fn read_byte(&mut self) -> Result<Option<u8>, PipeClosed> {
        match self {
            Self::Uart(uart) => uart.read_byte().map_err(|never| match never {}),
            Self::Pipes(pipes) => pipes.read_byte(),
        }
    }

    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), PipeClosed> {
        match self {
            Self::Uart(uart) => uart.write_bytes(bytes).map_err(|never| match never {}),
            Self::Pipes(pipes) => pipes.write_bytes(bytes),
        }
    }
}

/// One poll of the link: the one symbol the image checks start from for this image (it holds
/// the frame decoding, the tick and the answer, over either link).
#[unsafe(no_mangle)]
#[inline(never)]
fn dfmav_firmware_poll(server: &mut LinkServer, io: &mut Link<'_>) -> Result<Poll, PipeClosed> {
    server.poll(io)
}

/// `-append link=semihosting` on QEMU's command line selects the semihosting pipes.
const SEMIHOSTING_LINK: &[u8] = b"link=semihosting";

/// The link key, if the emulator's working directory holds `link.key` (32 hex digits): the
/// emulator's stand-in for a key provisioned in flash. `Err` for a file that is not a key.
fn provisioned_key() -> Result<Option<LinkKey>, ()> {
    let Some(mut file) = HostFile::open(b"link.key\0", Mode::Read) else {
        return Ok(None);
    };
    // A key, a newline and slack; a longer file is not a key file.
    let mut text = [0_u8; 129];
    let mut filled = 0;
    while let Some(rest) = text.get_mut(filled..) {
        match file.read(rest) {
            Some(0) => break,
            Some(count) if !rest.is_empty() => filled += count,
            _ => return Err(()),
        }
    }
    LinkKey::from_hex(text.get(..filled).ok_or(())?)
        .map(Some)
        .ok_or(())
}

/// Builds the server in `.bss` (it is kilobytes: its flight computer, which holds the
/// configuration flown or being uploaded) from the configuration in flash. A configuration
/// that does not validate (it does: build.rs checks it) would be refused to every simulator
/// until one uploads another.
#[inline(never)]
fn boot(key: Option<LinkKey>) -> &'static mut LinkServer {
    static mut SERVER: MaybeUninit<LinkServer> = MaybeUninit::uninit();
    // SAFETY: `main` calls this once, before anything else; the reference it returns is the
    // only one to `SERVER` there will ever be.
    let slot = unsafe { &mut *core::ptr::addr_of_mut!(SERVER) };
    slot.write(LinkServer::boot(&flight::CONFIG, key))
}

/// Stack painted below `main`'s frame at boot, bytes: more than the serving loop uses (its
/// static bound is under 7 KB: scripts/firmware_stack.py), less than either board's RAM.
const PAINT_DEPTH: usize = 56 * 1024;

#[entry]
fn main() -> ! {
    // The RAM the image uses: the server in `.bss`, and the stack (`main`'s frame, the boot and
    // what the serving loop uses below it, which the closing line reports).
    let painted = stack::paint(stack::pointer(), PAINT_DEPTH);
    // SAFETY: the only UART0 and SysTick owners in the program.
    let mut uart = unsafe { target::Uart::new(115_200) };
    // SAFETY: as above.
    let timer = unsafe { target::SysTick::new() };
    let key = match provisioned_key() {
        Ok(key) => key,
        Err(()) => {
            semihosting::console(
                b"dfmav-firmware: error: link.key is not a link key (32 hexadecimal digits)\n",
            );
            semihosting::exit(false)
        }
    };
    let server = boot(key);
    if server.parameter_hash() != flight::PARAMETER_HASH {
        // The simulator's handshake will refuse this image; say which side is off.
        semihosting::console(
            b"dfmav-firmware: warning: the parameter hash differs from the one build.rs computed\n",
        );
    }
    let mut link = if semihosting::command_line_contains(SEMIHOSTING_LINK) {
        let Some(pipes) = HostPipes::open() else {
            semihosting::console(
                b"dfmav-firmware: error: cannot open link.in and link.out in the emulator's working directory\n",
            );
            semihosting::exit(false)
        };
        Link::Pipes(pipes)
    } else {
        Link::Uart(UartIo::new(&mut uart))
    };
    let (ending, cost) = flight::serve(server, &mut link, &timer, dfmav_firmware_poll);
    let stats = server.stats();
    let mut line = semihosting::Line::new();
    line.push(b"dfmav-firmware: session ended: ");
    line.decimal(stats.evaluated as u32);
    line.push(b" evaluated, ");
    line.decimal(stats.repeated as u32);
    line.push(b" repeated, ");
    line.decimal(stats.out_of_sequence as u32);
    line.push(b" out of sequence, ");
    line.decimal(stats.rejected as u32);
    line.push(b" rejected, ");
    line.decimal(stats.unauthenticated as u32);
    line.push(b" unauthenticated, ");
    line.decimal(stats.replayed as u32);
    line.push(if key.is_some() {
        &b" replayed (signed link); "[..]
    } else {
        &b" replayed; "[..]
    });
    line.decimal(stats.uploads as u32);
    line.push(b" uploads, ");
    line.decimal(stats.param_sets as u32);
    line.push(b" parameters set, ");
    line.decimal((stats.upload_refusals + stats.param_refusals) as u32);
    line.push(b" upload or parameter requests refused; poll counts mean ");
    line.decimal(cost.mean_counts());
    line.push(b" max ");
    line.decimal(cost.max_counts);
    line.push(b" (SysTick at ");
    line.decimal(target::SysTick::COUNTS_PER_SECOND);
    line.push(b" Hz); stack ");
    line.decimal(
        u32::try_from(stack::top().saturating_sub(painted.start()) + painted.used())
            .unwrap_or(u32::MAX),
    );
    line.push(b" bytes\n");
    match ending {
        Ending::Ended => {}
        Ending::Idle => {
            line.push(b"dfmav-firmware: no frame from the simulator for 30 s: stopping\n")
        }
        Ending::Closed => line.push(b"dfmav-firmware: the simulator closed the link: stopping\n"),
    }
    semihosting::console(line.as_bytes());
    semihosting::exit(ending == Ending::Ended)
}
