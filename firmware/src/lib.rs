//! The flight computer as Cortex-M4F firmware (see `docs/firmware.md`): the board seam
//! (`board`), its port to QEMU's `mps2-an386` (`mps2`), the flight mode's HIL link loop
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
