//! The flight computer as Cortex-M4F firmware, for QEMU's `mps2-an386` (see
//! `docs/firmware.md`).
//!
//! This image runs the bench feed (`bench`; the flight mode is the `dfmav-firmware-link`
//! binary, `link_main.rs`): the paper scenario's recorded sensor frames, read through
//! semihosting, each ticked through `FlightComputer<f32, _>` with the tick timed by SysTick,
//! and the commands written back for a bit-for-bit comparison with the same ticks on the
//! host. The loop is generic over the board seam of `board`, which a real board implements.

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
use dfmav_firmware::{bench, board::ByteLink, semihosting, target};

/// Never reached from the firmware's code: `scripts/firmware-bench.sh` checks that the linked
/// image contains no panic path at all (no `core::panicking` symbol, so this handler is
/// discarded by the linker). If a panic path ever appears, it ends the emulation with failure.
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    semihosting::exit(false)
}

#[entry]
fn main() -> ! {
    // SAFETY: the only UART0 and SysTick owners in the program.
    let mut uart = unsafe { target::Uart::new(115_200) };
    // SAFETY: as above.
    let timer = unsafe { target::SysTick::new() };
    uart.write_all(b"dfmav-firmware: bench feed\r\n");
    let outcome = bench::run(&timer);
    match outcome {
        Ok(ticks) => {
            uart.write_all(b"dfmav-firmware: ticks ");
            write_decimal(&mut uart, ticks);
            uart.write_all(b"\r\n");
        }
        Err(error) => {
            uart.write_all(b"dfmav-firmware: error: ");
            uart.write_all(error.message().as_bytes());
            uart.write_all(b"\r\n");
        }
    }
    semihosting::exit(outcome.is_ok())
}

fn write_decimal<L: ByteLink>(link: &mut L, value: u32) {
    let mut digits = [0_u8; 10];
    let mut rest = value;
    let mut start = digits.len();
    for slot in digits.iter_mut().rev() {
        *slot = b'0' + (rest % 10) as u8;
        rest /= 10;
        start -= 1;
        if rest == 0 {
            break;
        }
    }
    link.write_all(digits.get(start..).unwrap_or_default());
}
