//! Stack depth by painting: fill the unused stack below the caller with a pattern, run the
//! code, then find the deepest word it overwrote.

use core::ptr::{read_volatile, write_volatile};

const PAINT: u32 = 0x5AFE_C0DE;
/// Left unpainted just below the caller's stack pointer: the painting function's own frame.
const GUARD: usize = 128;

/// A painted stretch of stack below a stack pointer.
pub struct Painted {
    top: usize,
    bottom: usize,
}

/// The top of the stack (the end of RAM), from cortex-m-rt's linker script.
pub fn top() -> usize {
    unsafe extern "C" {
        static _stack_start: u32;
    }
    // Only the symbol's address is taken, never its value.
    core::ptr::addr_of!(_stack_start) as usize
}

/// The current stack pointer.
#[inline(always)]
pub fn pointer() -> usize {
    cortex_m::register::msp::read() as usize
}

/// Paints `depth` bytes below `top` (a stack pointer read by the caller), except the first
/// [`GUARD`] bytes.
#[inline(never)]
pub fn paint(top: usize, depth: usize) -> Painted {
    let top = top & !3;
    let bottom = top.saturating_sub(depth);
    let mut address = bottom;
    while address < top.saturating_sub(GUARD) {
        // SAFETY: below the stack pointer, inside the RAM region the linker script gives the
        // stack (the caller keeps `depth` well inside it); nothing lives there yet.
        unsafe { write_volatile(address as *mut u32, PAINT) };
        address += 4;
    }
    Painted { top, bottom }
}

impl Painted {
    /// The stack pointer the painting started below.
    pub fn start(&self) -> usize {
        self.top
    }

    /// Bytes used below `top` since [`paint`]: at least [`GUARD`], the unpainted part.
    pub fn used(&self) -> usize {
        let mut address = self.bottom;
        while address < self.top.saturating_sub(GUARD) {
            // SAFETY: the same words `paint` wrote.
            if unsafe { read_volatile(address as *const u32) } != PAINT {
                break;
            }
            address += 4;
        }
        self.top - address.min(self.top.saturating_sub(GUARD))
    }
}
