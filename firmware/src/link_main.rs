//! The flight computer as Cortex-M4F firmware, for QEMU's `mps2-an386`, in its flight mode:
//! the HIL link's serving loop on UART0 (`flight`), in lockstep with the simulator
//! (`dfmav run SCENARIO --hil-spawn=qemu`, `docs/firmware.md`).
//!
//! UART0 carries nothing but link frames. Diagnostics go to the emulator's console through
//! semihosting, which also ends the emulation: with success after the simulator's `Bye`, with
//! failure when the link stays silent for `flight::IDLE_SECONDS`.

#![no_std]
#![no_main]
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use cortex_m_rt::entry;
use dfmav_firmware::board::TickTimer as _;
use dfmav_firmware::flight::{self, Ending, LinkServer, UartIo};
use dfmav_firmware::{mps2, semihosting};
use dfmav_link::Poll;

/// Never reached: `scripts/firmware-bench.sh` checks that the image has no panic path (see
/// the bench binary's handler).
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    semihosting::exit(false)
}

/// One poll of the link: the one symbol the image checks start from for this image (it holds
/// the frame decoding, the tick and the answer).
#[unsafe(no_mangle)]
#[inline(never)]
pub fn dfmav_firmware_poll(server: &mut LinkServer, io: &mut UartIo<'_, mps2::Uart0>) -> Poll {
    match server.poll(io) {
        Ok(poll) => poll,
        Err(never) => match never {},
    }
}

#[entry]
fn main() -> ! {
    // SAFETY: the only UART0 and SysTick owners in the program.
    let mut uart = unsafe { mps2::Uart0::new(115_200) };
    // SAFETY: as above.
    let timer = unsafe { mps2::SysTick::new() };
    let mut server = match LinkServer::new(&flight::config()) {
        Ok(server) => server,
        Err(_) => {
            semihosting::console(
                b"dfmav-firmware: error: the flight computer's configuration was rejected\n",
            );
            semihosting::exit(false)
        }
    };
    if server.parameter_hash() != flight::PARAMETER_HASH {
        // The simulator's handshake will refuse this image; say which side is off.
        semihosting::console(
            b"dfmav-firmware: warning: the parameter hash differs from the one build.rs computed\n",
        );
    }
    let (ending, cost) = flight::serve(&mut server, &mut uart, &timer, dfmav_firmware_poll);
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
    line.push(b" rejected; poll counts mean ");
    line.decimal(cost.mean_counts());
    line.push(b" max ");
    line.decimal(cost.max_counts);
    line.push(b" (SysTick at ");
    line.decimal(mps2::SysTick::COUNTS_PER_SECOND);
    line.push(b" Hz)\n");
    if ending == Ending::Idle {
        line.push(b"dfmav-firmware: no frame from the simulator for 30 s: stopping\n");
    }
    semihosting::console(line.as_bytes());
    semihosting::exit(ending == Ending::Ended)
}
