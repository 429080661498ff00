//! The flight computer as Cortex-M4F firmware (see `docs/firmware.md`): the board seam
//! (`board`), its ports to QEMU's `mps2-an386` (`mps2`) and to an STM32F405 on its vendor
//! PAC (`stm32`, QEMU's `netduinoplus2`), the core's timer (`systick`), the flight mode's HIL link loop
//! (`flight`), the bench feed (`bench`, `feed`) and the host services they use in the emulator
//! (`semihosting`, `stack`).

#![no_std]
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]
#![warn(missing_docs)]

pub mod bench;
pub mod board;
pub mod feed;
pub mod flight;
pub mod mps2;
pub mod semihosting;
pub mod stack;
#[cfg(feature = "stm32f405")]
pub mod stm32;
pub mod systick;
pub mod vectors;

/// The board the image is built for: QEMU's `mps2-an386` by default, the STM32F405 of QEMU's
/// `netduinoplus2` with the `stm32f405` feature (`docs/firmware.md`, "A second board").
#[cfg(not(feature = "stm32f405"))]
pub use mps2 as target;
/// See above.
#[cfg(feature = "stm32f405")]
pub use stm32 as target;
