//! The board support for QEMU's `mps2-an386` (ARM AN386: Cortex-M4F on the MPS2 board):
//! the CMSDK APB UART0 at `0x4000_4000` and the core's SysTick timer ([`crate::systick`]).
//!
//! No published driver crate covers the CMSDK APB UART, so it is these few registers
//! (ARM DDI 0479, "Cortex-M System Design Kit", section 4.3):
//!
//! | offset | register | bits used |
//! |---|---|---|
//! | `0x00` | `DATA` | the byte |
//! | `0x04` | `STATE` | 0 TX buffer full, 1 RX buffer full |
//! | `0x08` | `CTRL` | 0 TX enable, 1 RX enable |
//! | `0x10` | `BAUDDIV` | PCLK / baud, at least 16 |

use core::ptr::{read_volatile, write_volatile};

use crate::board::ByteLink;

/// The board's peripheral clock, Hz (25 MHz on the MPS2 FPGA images, and in QEMU).
pub const SYSTEM_CLOCK_HZ: u32 = 25_000_000;

const UART0_BASE: usize = 0x4000_4000;
const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const BAUDDIV: usize = 0x10;
const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;
const CTRL_TX_ENABLE: u32 = 1 << 0;
const CTRL_RX_ENABLE: u32 = 1 << 1;

/// UART0, polled (no interrupts).
pub struct Uart0 {
    _private: (),
}

impl Uart0 {
    /// Enables UART0's transmitter and receiver at `baud` (8N1 is the hardware's only format).
    ///
    /// # Safety
    /// At most one `Uart0` may exist: it owns the peripheral's registers.
    pub unsafe fn new(baud: u32) -> Self {
        let divider = (SYSTEM_CLOCK_HZ / baud.max(1)).max(16);
        // SAFETY: the registers are those of the MPS2 memory map and the caller owns them.
        unsafe {
            write_volatile((UART0_BASE + BAUDDIV) as *mut u32, divider);
            write_volatile(
                (UART0_BASE + CTRL) as *mut u32,
                CTRL_TX_ENABLE | CTRL_RX_ENABLE,
            );
        }
        Self { _private: () }
    }

    fn state(&self) -> u32 {
        // SAFETY: a read of UART0's status register, which has no side effect.
        unsafe { read_volatile((UART0_BASE + STATE) as *const u32) }
    }
}

impl ByteLink for Uart0 {
    fn write_byte(&mut self, byte: u8) {
        while self.state() & STATE_TX_FULL != 0 {}
        // SAFETY: `self` owns UART0; the transmit buffer is empty.
        unsafe { write_volatile((UART0_BASE + DATA) as *mut u32, u32::from(byte)) }
    }

    fn read_byte(&mut self) -> Option<u8> {
        if self.state() & STATE_RX_FULL == 0 {
            return None;
        }
        // SAFETY: `self` owns UART0; reading DATA takes the received byte.
        let data = unsafe { read_volatile((UART0_BASE + DATA) as *const u32) };
        Some((data & 0xFF) as u8)
    }
}

/// The core's SysTick at the 25 MHz processor clock: one count is exactly 40 instructions in
/// QEMU with `-icount shift=0` (`docs/firmware.md`, "Measuring").
pub type SysTick = crate::systick::SysTick<SYSTEM_CLOCK_HZ>;

/// The link's serial port.
pub type Uart = Uart0;

/// The board's name, for messages.
pub const BOARD: &str = "mps2-an386";
