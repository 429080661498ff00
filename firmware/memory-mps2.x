/* QEMU's mps2-an386 (ARM's AN386 FPGA image for the MPS2 board: a Cortex-M4 with the
   single-precision FPU). Code in SSRAM1 at 0x0000_0000, data in SSRAM2/3 at 0x2000_0000, 4 MB
   each on the board. The firmware uses a small part of either; scripts/firmware-bench.sh checks
   the image against the 32 KB flash budget of docs/firmware.md. On an STM32F4 this file becomes
   FLASH 0x0800_0000 (1 MB on an F407) and RAM 0x2000_0000 (128 KB). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
