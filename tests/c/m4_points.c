/*
 * m4_points.c - runs every agent's step of a generated team on recorded points and prints
 * one line per call, "<agent> <t> <status> <u_0> ... <eps> <H>" (%.17g); used by
 * tests/test_firmware_m4.py on the host and on QEMU's mps2-an386, and by
 * benchmarks/bench_m4.py.
 *
 * With -DM4_MEASURE (Cortex-M only) it prints instead, per agent,
 * "measure <agent> <calls> <mean instructions> <max instructions> <stack bytes>":
 * instructions from SysTick, which under `qemu-system-arm -icount shift=0` advances once per
 * fixed number of executed instructions (calibrated below on a loop of known length), and
 * the stack high-water mark of the step calls (the stack is painted before them).
 * Points: POINTS_HEADER (written by tests/m4run.py); team: TFCBF_TEAM_HEADER / TFCBF_TEAM.
 */
#include <stdint.h>
#include <stdio.h>

#include "tfcbf_team.h"
#include TFCBF_TEAM_HEADER
#include POINTS_HEADER

#ifdef TFCBF_EXAMPLE_SEMIHOSTING
#include <stdlib.h>
#endif

#ifdef M4_MEASURE
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define PAINT 0xC5C5C5C5u

extern uint32_t __stack_bottom;

static uint32_t ticks(void) { return SYST_CVR; } /* counts down */

/* SysTick ticks of a loop of 2 * n instructions (subs + taken bne). */
static uint32_t loop_ticks(uint32_t n)
{
    uint32_t t0 = ticks(), t1;
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    t1 = ticks();
    return (t0 - t1) & 0x00FFFFFFu;
}

static __attribute__((noinline)) uint32_t paint(void)
{
    volatile uint32_t *p = &__stack_bottom;
    uint32_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    while ((uint32_t)p < sp - 256u) {
        *p++ = PAINT;
    }
    return sp;
}

static uint32_t high_water(uint32_t sp)
{
    const uint32_t *p = &__stack_bottom;
    while (*p == PAINT) {
        ++p;
    }
    return sp - (uint32_t)p;
}
#endif

int main(void)
{
    const tfcbf_team *team = &TFCBF_TEAM;
    int k, j;
#ifdef M4_MEASURE
    double per_tick;
    uint32_t base;
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u; /* enable, processor clock, no interrupt */
    per_tick = 2000000.0 / (double)loop_ticks(1000000u);
    base = ticks();
    base = (base - ticks()) & 0x00FFFFFFu; /* the cost of two reads */
#endif
    for (k = 0; k < team->n_agents; ++k) {
        const tfcbf_agent_desc *a = &team->agents[k];
#ifdef M4_MEASURE
        double sum = 0.0, worst = 0.0;
        uint32_t sp = paint();
#endif
        for (j = points_start[k]; j < points_start[k + 1]; ++j) {
            tfcbf_real u[POINTS_MAX_M], eps = TFCBF_R(0.0), H = TFCBF_R(0.0);
            int status;
#ifdef M4_MEASURE
            uint32_t t0 = ticks(), t1;
            double n;
            status = a->step(&points_xbar[j * POINTS_MAX_NBAR], points_t[j], u, &eps, &H);
            t1 = ticks();
            n = (double)(((t0 - t1) & 0x00FFFFFFu) - base) * per_tick;
            sum += n;
            worst = n > worst ? n : worst;
            (void)status;
#else
            int i;
            for (i = 0; i < a->m; ++i) {
                u[i] = TFCBF_R(0.0);
            }
            status = a->step(&points_xbar[j * POINTS_MAX_NBAR], points_t[j], u, &eps, &H);
            printf("%s %.17g %d", a->name, (double)points_t[j], status);
            for (i = 0; i < a->m; ++i) {
                printf(" %.17g", (double)u[i]);
            }
            printf(" %.17g %.17g\n", (double)eps, (double)H);
#endif
        }
#ifdef M4_MEASURE
        printf("measure %s %d %.1f %.1f %lu\n", a->name, points_start[k + 1] - points_start[k],
               sum / (double)(points_start[k + 1] - points_start[k]), worst,
               (unsigned long)high_water(sp));
#endif
    }
    return 0;
}
