/* Linker script: Cortex-M4F on the MPS2-AN386 board model (qemu -machine mps2-an386).
 * The board has 4 MiB of code SRAM at 0x0 and 4 MiB of data SRAM at 0x20000000; the regions
 * below are cut to a 168 MHz STM32F4-class part (1 MiB flash, 128 KiB RAM), so a build that
 * links here fits such a part.  The image is loaded (and would be flashed) at 0x0; .data is
 * copied to RAM and .bss zeroed by Reset_Handler (startup_cm4.c). */
ENTRY(Reset_Handler)

MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

STACK_SIZE = 8K;

SECTIONS
{
  .text :
  {
    KEEP(*(.isr_vector))
    *(.text .text.*)
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > FLASH

  .ARM.exidx :
  {
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
  } > FLASH

  . = ALIGN(4);
  __data_load = .;
  .data : AT (__data_load)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > RAM

  .bss (NOLOAD) :
  {
    __bss_start = .;
    *(.bss .bss.* COMMON)
    . = ALIGN(8);
    __bss_end = .;
  } > RAM

  .stack (NOLOAD) :
  {
    . = ALIGN(8);
    __stack_bottom = .;
    . += STACK_SIZE;
    __stack_top = .;
  } > RAM

  /* newlib's sbrk is not linked: no heap */
  /DISCARD/ : { *(.ARM.attributes.discard) }
}
