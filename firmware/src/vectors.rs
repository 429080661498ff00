//! The device part of the vector table: 16 interrupt vectors, all to cortex-m-rt's default
//! handler, instead of the 240 that cortex-m-rt puts in without a device crate (960 bytes of
//! flash). The images enable no interrupt (the UARTs are polled, the timer is the core's
//! SysTick, an exception before these): no vector here is ever taken, and the default handler
//! would catch one that were. `build.rs` gives the linker an empty `device.x` (the handlers a
//! device crate would name).

/// One entry of the vector table.
#[repr(C)]
pub union Vector {
    handler: unsafe extern "C" fn(),
}

unsafe extern "C" {
    /// cortex-m-rt's default handler (an endless loop, or the image's own).
    fn DefaultHandler();
}

/// Interrupts 0 to 15: the default handler.
#[unsafe(link_section = ".vector_table.interrupts")]
#[unsafe(no_mangle)]
pub static __INTERRUPTS: [Vector; 16] = [const {
    Vector {
        handler: DefaultHandler,
    }
}; 16];
