/*
 * startup_mps2_an386.c - minimal start-up code for QEMU's mps2-an386 board (Cortex-M4F),
 * enough to run the example and the benchmarks under emulation; with mps2_an386.ld.
 *
 * Reset: enable the FPU (CP10/CP11 full access in CPACR, before any floating-point
 * instruction), copy .data from flash, clear .bss, open the semihosting channel when built
 * with -DTFCBF_EXAMPLE_SEMIHOSTING (newlib's rdimon: printf goes to the host's stdout),
 * run main() and pass its return value to exit(), which ends QEMU through semihosting.
 * Every other exception parks the core in a loop (a test's timeout catches it).
 */
#include <stdint.h>
#include <stdlib.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, __stack_top;
extern int main(void);
#ifdef TFCBF_EXAMPLE_SEMIHOSTING
extern void initialise_monitor_handles(void);
#endif

void Reset_Handler(void);
void Default_Handler(void);

#define CPACR (*(volatile uint32_t *)0xE000ED88u)

void Default_Handler(void)
{
    for (;;) {
    }
}

void Reset_Handler(void)
{
    const uint32_t *src = &_sidata;
    uint32_t *dst;
    CPACR |= 0xFu << 20; /* CP10, CP11: full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    for (dst = &_sdata; dst < &_edata;) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss;) {
        *dst++ = 0u;
    }
#ifdef TFCBF_EXAMPLE_SEMIHOSTING
    initialise_monitor_handles();
#endif
    exit(main());
}

/* Initial stack pointer, then the 15 system exceptions (reset first); no interrupts used. */
__attribute__((section(".vectors"), used)) static const uintptr_t vectors[16] = {
    (uintptr_t)&__stack_top,      (uintptr_t)Reset_Handler,   (uintptr_t)Default_Handler,
    (uintptr_t)Default_Handler,   (uintptr_t)Default_Handler, (uintptr_t)Default_Handler,
    (uintptr_t)Default_Handler,   0u, 0u, 0u, 0u,             (uintptr_t)Default_Handler,
    (uintptr_t)Default_Handler,   0u,                         (uintptr_t)Default_Handler,
    (uintptr_t)Default_Handler,
};
