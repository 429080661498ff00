//! The board support for QEMU's `mps2-an386` (ARM AN386: Cortex-M4F on the MPS2 board):
//! the CMSDK APB UART0 at `0x4000_4000` and the core's SysTick timer.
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

use crate::board::{ByteLink, TickTimer};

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

const SYST_CSR: usize = 0xE000_E010;
const SYST_RVR: usize = 0xE000_E014;
const SYST_CVR: usize = 0xE000_E018;
/// `ENABLE` and `CLKSOURCE` (the processor clock), no interrupt.
const SYST_CSR_RUN: u32 = 0b101;
const SYST_MAX: u32 = 0x00FF_FFFF;

/// SysTick as a free-running 24-bit up-counter at the 25 MHz processor clock.
///
/// In QEMU with `-icount shift=0` each instruction takes 1 ns of virtual time, so one count is
/// exactly 40 instructions (`docs/firmware.md`, "Measuring").
pub struct SysTick {
    _private: (),
}

impl SysTick {
    /// Starts SysTick free-running from its largest reload value.
    ///
    /// # Safety
    /// At most one `SysTick` may exist, and nothing else may use the SysTick registers.
    pub unsafe fn new() -> Self {
        // SAFETY: the core's SysTick registers, owned by the caller.
        unsafe {
            write_volatile(SYST_CSR as *mut u32, 0);
            write_volatile(SYST_RVR as *mut u32, SYST_MAX);
            write_volatile(SYST_CVR as *mut u32, 0);
            write_volatile(SYST_CSR as *mut u32, SYST_CSR_RUN);
        }
        Self { _private: () }
    }
}

impl TickTimer for SysTick {
    const COUNTS_PER_SECOND: u32 = SYSTEM_CLOCK_HZ;
    const BITS: u32 = 24;

    fn counts(&self) -> u32 {
        // SAFETY: reading the current value has no side effect. SysTick counts down, so the
        // complement counts up.
        let down = unsafe { read_volatile(SYST_CVR as *const u32) };
        SYST_MAX - (down & SYST_MAX)
    }
}
