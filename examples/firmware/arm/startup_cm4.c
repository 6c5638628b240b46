/* Start-up code for a Cortex-M4F: vector table, reset (copy .data, zero .bss, paint the
 * stack, enable the FPU), fault handlers.  Symbols come from mps2_an386.ld. */
#include <stdint.h>

#include "semihost.h"

extern uint32_t __data_load, __data_start, __data_end, __bss_start, __bss_end;
extern uint32_t __stack_bottom, __stack_top;
extern int main(void);
void Reset_Handler(void);
void Default_Handler(void);
void HardFault_Handler(void);
void SysTick_Handler(void);

#define STACK_PAINT 0x5AA5C33Cu
#define SCB_CPACR (*(volatile uint32_t*)0xE000ED88u)

typedef void (*vector)(void);

__attribute__((section(".isr_vector"), used))
const vector ftc_vectors[16 + 32] = {
  (vector)&__stack_top,   /* initial SP */
  Reset_Handler,
  Default_Handler,        /* NMI */
  HardFault_Handler,
  HardFault_Handler,      /* MemManage */
  HardFault_Handler,      /* BusFault */
  HardFault_Handler,      /* UsageFault */
  0, 0, 0, 0,
  Default_Handler,        /* SVCall */
  Default_Handler,        /* DebugMonitor */
  0,
  Default_Handler,        /* PendSV */
  SysTick_Handler,
  /* external interrupts 0..31: unused */
  Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
  Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
  Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
  Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
  Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
  Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
  Default_Handler, Default_Handler,
};

/* Bytes of stack ever used: the painted words that were overwritten. */
uint32_t ftc_stack_used(void) {
  const uint32_t* p = &__stack_bottom;
  while (p < &__stack_top && *p == STACK_PAINT) ++p;
  return (uint32_t)((const char*)&__stack_top - (const char*)p);
}

uint32_t ftc_stack_size(void) { return (uint32_t)((const char*)&__stack_top - (const char*)&__stack_bottom); }

__attribute__((naked, noreturn)) void Reset_Handler(void) {
  /* Paint the whole stack while nothing lives on it yet, then call the C part. */
  __asm volatile(
      "ldr r0, =__stack_bottom\n"
      "ldr r1, =__stack_top\n"
      "ldr r2, =0x5AA5C33C\n"
      "1: cmp r0, r1\n"
      "bhs 2f\n"
      "str r2, [r0], #4\n"
      "b 1b\n"
      "2: ldr sp, =__stack_top\n"
      "b ftc_reset_c\n");
}

__attribute__((noreturn, used)) void ftc_reset_c(void) {
  uint32_t *src = &__data_load, *dst = &__data_start;
  while (dst < &__data_end) *dst++ = *src++;
  for (dst = &__bss_start; dst < &__bss_end; ++dst) *dst = 0;
  SCB_CPACR |= 0xFu << 20;   /* CP10, CP11: full access to the FPU */
  __asm volatile("dsb\n isb" ::: "memory");
  sh_exit(main());
}

void Default_Handler(void) {
  sh_puts("ftc: unexpected interrupt\n");
  sh_exit(3);
}

void HardFault_Handler(void) {
  sh_puts("ftc: hard fault\n");
  sh_exit(4);
}
