/* QEMU mps2-an500 (Cortex-M7): ZBT SSRAM1 at 0x0 holds the image, SSRAM2/3 at 0x20000000 the
 * data. The lengths are those of an STM32F765/F767 (PX4 FMUv5): 2 MiB flash, 512 KiB SRAM, so
 * that the link fails if the firmware would not fit that part. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 2048K
  RAM   : ORIGIN = 0x20000000, LENGTH = 512K
}
