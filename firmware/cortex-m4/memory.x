/* mps2-an386 (Cortex-M4F, as qemu emulates it): code memory at 0x0, SRAM at 0x2000_0000.
   The lengths are the firmware's budget, not the board's (4 MiB each): 32 KiB of flash and
   8 KiB of RAM for data, bss and the stack together, so that the linker refuses a build past
   them, and the stack check (src/lib.rs) reports how much of what remains the stack used.
   A board's own memory.x gives its real sizes. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 32K
  RAM   : ORIGIN = 0x20000000, LENGTH = 8K
}
