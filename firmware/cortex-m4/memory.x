/* mps2-an386 (Cortex-M4F, as qemu emulates it): code memory at 0x0, SRAM at 0x2000_0000.
   The lengths of FLASH and RAM are the firmware's budget, not the board's (4 MiB each): 32 KiB
   of flash and 8 KiB of RAM for data, bss and the stack together, so that the linker refuses a
   build past them, and the stack check (src/lib.rs) reports how much of what remains the stack
   used. A board's own memory.x gives its real sizes.

   TAPE is the emulator's input, not the firmware's memory: the board's 16 MiB PSRAM at
   0x2100_0000 (qemu's mps2 "system memory"), where the host puts the tape with qemu's
   `-device loader` before the core starts. It is outside the RAM budget and the linker places
   nothing in it; the harness only reads it, within the length its header declares. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 32K
  RAM   : ORIGIN = 0x20000000, LENGTH = 8K
  TAPE  : ORIGIN = 0x21000000, LENGTH = 16M
}

__tape_start = ORIGIN(TAPE);
__tape_end = ORIGIN(TAPE) + LENGTH(TAPE);
