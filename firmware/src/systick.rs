//! The Cortex-M core's SysTick as a free-running counter, on every board (it is part of the
//! core, not of the chip).

use core::ptr::{read_volatile, write_volatile};

use crate::board::TickTimer;

const SYST_CSR: usize = 0xE000_E010;
const SYST_RVR: usize = 0xE000_E014;
const SYST_CVR: usize = 0xE000_E018;
/// `ENABLE` and `CLKSOURCE` (the processor clock), no interrupt.
const SYST_CSR_RUN: u32 = 0b101;
const SYST_MAX: u32 = 0x00FF_FFFF;

/// SysTick as a free-running 24-bit up-counter at the processor clock, `HZ`.
pub struct SysTick<const HZ: u32> {
    _private: (),
}

impl<const HZ: u32> SysTick<HZ> {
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

impl<const HZ: u32> TickTimer for SysTick<HZ> {
    const COUNTS_PER_SECOND: u32 = HZ;
    const BITS: u32 = 24;

    fn counts(&self) -> u32 {
        // SAFETY: reading the current value has no side effect. SysTick counts down, so the
        // complement counts up.
        let down = unsafe { read_volatile(SYST_CVR as *const u32) };
        SYST_MAX - (down & SYST_MAX)
    }
}
