//! The board-support seam: what the flight loop needs from a board, in `core` only.
//!
//! The loops (the flight mode's HIL link loop, `flight::serve`, and the bench feed) are generic
//! over these two traits, so porting the firmware to a real flight controller is implementing
//! them for its UART and a timer, and a `memory.x` for its memory (`docs/firmware.md`,
//! "Porting").
//!
//! For an STM32F4 (the example port):
//! - [`ByteLink`] on USART2 (PA2 TX, PA3 RX, alternate function 7): `write_byte` waits for
//!   `SR.TXE` and writes `DR`; `read_byte` returns `DR` when `SR.RXNE` is set (reading `DR`
//!   clears it and, read after `SR`, also clears an overrun `SR.ORE`). Enable with `CR1.UE`,
//!   `CR1.TE`, `CR1.RE`; `BRR` = `f_PCLK1 / baud` (42 MHz / 921 600 -> 46 on a 168 MHz F407).
//! - [`TickTimer`] on the DWT cycle counter (`DEMCR.TRCENA`, `DWT_CTRL.CYCCNTENA`): 32 bits at
//!   the core clock, so [`TickTimer::COUNTS_PER_SECOND`] is 168 000 000 and one count is one
//!   cycle. (QEMU does not emulate `CYCCNT`, which reads 0 there; the MPS2 port uses SysTick.)

/// A byte-wide, polled serial link to the host.
///
/// Contract: bytes arrive in the order they were written; neither method allocates or panics;
/// `write_byte` may block (polling) until the transmitter takes the byte, `read_byte` never
/// blocks.
pub trait ByteLink {
    /// Sends one byte, waiting while the transmitter is full.
    fn write_byte(&mut self, byte: u8);
    /// The received byte, if one is waiting.
    fn read_byte(&mut self) -> Option<u8>;
    /// Sends every byte of `bytes`, in order.
    fn write_all(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.write_byte(byte);
        }
    }
}

/// A free-running counter to time the tick with.
///
/// Contract: `counts` increases by one every `1 / COUNTS_PER_SECOND` s and wraps modulo
/// `2^BITS`; [`TickTimer::elapsed`] is exact for spans shorter than one wrap.
pub trait TickTimer {
    /// Counter frequency, Hz.
    const COUNTS_PER_SECOND: u32;
    /// Counter width, bits (1..=32).
    const BITS: u32;
    /// The counter now.
    fn counts(&self) -> u32;
    /// Counts from `start` (an earlier [`TickTimer::counts`]) to now.
    fn elapsed(&self, start: u32) -> u32 {
        let mask = if Self::BITS >= 32 {
            u32::MAX
        } else {
            (1_u32 << Self::BITS) - 1
        };
        self.counts().wrapping_sub(start) & mask
    }
}
