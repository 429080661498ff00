/* The STM32F405RG of QEMU's netduinoplus2 (and of the board): 1 MB of flash at 0x0800_0000
   (aliased at 0 at boot), 128 KB of SRAM at 0x2000_0000 (the 64 KB of CCM RAM unused).
   scripts/firmware-bench.sh checks the image against the flight images' 64 KB budget. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
