/* The on-board core as the ECU runs it, the same program on the host and on a target:
 * core_ecu FRAMES reads a file of frame_file.h's format (ecu_diag/core/frames.py) and hands
 * every frame to Com (com_receive); each tick Com completes (and the one com_flush hands on
 * at the end) goes to diagnosis System CORE_SYSTEM's step (1, 2 or 3: -DCORE_SYSTEM=N) with
 * the messages not timed out as usable, and the step reports its outputs once, to
 * report(), which prints them:
 *
 *   TICK candidates alarmed gear : valid alarm r T T_over_J bound  (one group per test)
 *   health unknown_id bad_dlc bad_crc bad_counter out_of_range timeouts outages ticks
 *
 * TICK is the plant's tick, candidates and alarmed the outputs' bitmasks in hexadecimal,
 * the integers decimal, every real exact as a hexadecimal float in the form of C99's %a
 * (frame_io.h). The last line holds Com's counters.
 *
 * Built with -DCORE_COST for the Cortex-M4 (make firmware's core_system<N>_cost.elf), it
 * prints instead, for each tick, what Com (every com_receive of the tick's frames) and the
 * step cost in SysTick counts on the core clock, less the count of an empty interval:
 *
 *   cost TICK com step
 *
 * Under QEMU with -icount shift=0 (one instruction per ns of virtual time) and the
 * MPS2-AN386's 25 MHz core clock, a count is 40 instructions. On the host (not __arm__) a
 * count is a nanosecond of CLOCK_MONOTONIC.
 *
 * Exit status 0; 1 when the file cannot be read or is not of the format; 2 on a wrong
 * command line. Static memory only; the loop stops after FRAME_FILE_MAX_RECORDS frames. */
#if defined(CORE_COST) && !defined(__arm__)
#define _POSIX_C_SOURCE 199309L             /* clock_gettime */
#include <time.h>
#endif
#include <stdio.h>

#include "calibration.h"
#include "com.h"
#include "diagnosis.h"
#include "frame_io.h"

#if CORE_SYSTEM == 1
#include "system1.h"
#define SYSTEM_STATE system1_state_t
#define SYSTEM_INIT system1_init
#define SYSTEM_STEP system1_step
#elif CORE_SYSTEM == 2
#include "system2.h"
#define SYSTEM_STATE system2_state_t
#define SYSTEM_INIT system2_init
#define SYSTEM_STEP system2_step
#elif CORE_SYSTEM == 3
#include "system3.h"
#define SYSTEM_STATE system3_state_t
#define SYSTEM_INIT system3_init
#define SYSTEM_STEP system3_step
#else
#error "CORE_SYSTEM: 1, 2 or 3"
#endif

#define LINE_CHARS (64 + CORE_MAX_TESTS * 120)   /* 4 hex reals of at most 25 characters a test */

static com_t com;
static com_tick_t ticks[2];
static SYSTEM_STATE state;
static diag_outputs_t outputs;
static char line[LINE_CHARS];
static int64_t current_tick;

#if defined(CORE_COST) && !defined(__arm__)
/* the host: nanoseconds of the monotonic clock */
static uint32_t cost_empty;

static uint32_t cost_now(void)
{
    struct timespec t;
    (void)clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint32_t)((uint64_t)t.tv_sec * 1000000000u + (uint64_t)t.tv_nsec);
}

/* the clock's own cost: the least of many empty intervals (a single one can be a slow
 * first call, which would make every step look shorter than it is) */
static void cost_start(void)
{
    cost_empty = UINT32_MAX;
    for (int i = 0; i < 1000; i++) {
        const uint32_t a = cost_now();
        const uint32_t d = cost_now() - a;
        cost_empty = d < cost_empty ? d : cost_empty;
    }
}

static uint32_t cost_since(uint32_t start)
{
    const uint32_t d = cost_now() - start;
    return d > cost_empty ? d - cost_empty : 0u;
}

#define COST_NOW() cost_now()
static uint32_t cost_com;
#elif defined(CORE_COST)
/* the Cortex-M4's SysTick: control, reload and current value (counting down, 24 bits) */
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_MASK 0x00FFFFFFu

static uint32_t cost_com;          /* counts of the tick's com_receive calls so far */
static uint32_t cost_empty;        /* counts of an empty interval */

static void cost_start(void)
{
    SYST_RVR = SYST_MASK;
    SYST_CVR = 0u;
    SYST_CSR = 0x5u;               /* enabled, on the core clock, no interrupt */
    const uint32_t a = SYST_CVR;
    const uint32_t b = SYST_CVR;
    cost_empty = (a - b) & SYST_MASK;
}

static uint32_t cost_since(uint32_t start)
{
    const uint32_t d = (start - SYST_CVR) & SYST_MASK;
    return d > cost_empty ? d - cost_empty : 0u;
}

#define COST_NOW() SYST_CVR
#endif

#ifndef CORE_COST
static char *put_hex32(char *p, uint32_t x)
{
    static const char hex[] = "0123456789abcdef";
    p = put(p, " 0x");
    int shift = 28;
    while (shift > 0 && ((x >> (uint32_t)shift) & 0xFu) == 0u) {
        shift -= 4;
    }
    for (; shift >= 0; shift -= 4) {
        *p++ = hex[(x >> (uint32_t)shift) & 0xFu];
    }
    return p;
}

/* the reporting call: one line of the tick's outputs */
static void report(void *ctx, const diag_outputs_t *out)
{
    (void)ctx;
    char *p = put_decimal(line, (unsigned long)current_tick);
    p = put_hex32(p, out->candidates);
    p = put_hex32(p, out->alarmed);
    *p++ = ' ';
    p = put_decimal(p, (unsigned long)(out->gear >= 0 ? out->gear : 0));
    p = put(p, " :");
    for (int32_t k = 0; k < out->n_tests && k < CORE_MAX_TESTS; k++) {
        const diag_test_result_t *t = &out->tests[k];
        p = put(p, t->valid ? " 1" : " 0");
        p = put(p, t->alarm ? " 1" : " 0");
        p = put_hex(p, (double)t->r);
        p = put_hex(p, (double)t->T);
        p = put_hex(p, (double)t->T_over_J);
        p = put_hex(p, (double)t->bound);
    }
    *p++ = '\n';
    *p = '\0';
    fputs(line, stdout);
}
#endif

static void diagnose(const com_tick_t *t)
{
    current_tick = t->tick;
#ifdef CORE_COST
    const uint32_t start = COST_NOW();
    SYSTEM_STEP(&CORE_CALIBRATION, &state, t->values, diag_usable(t->timed_out), &outputs,
                NULL, NULL);
    const uint32_t step = cost_since(start);
    char *p = put(line, "cost ");
    p = put_decimal(p, (unsigned long)current_tick);
    *p++ = ' ';
    p = put_decimal(p, cost_com);
    *p++ = ' ';
    p = put_decimal(p, step);
    *p++ = '\n';
    *p = '\0';
    fputs(line, stdout);
    cost_com = 0u;
#else
    SYSTEM_STEP(&CORE_CALIBRATION, &state, t->values, diag_usable(t->timed_out), &outputs,
                report, NULL);
#endif
}

static void on_record(void *ctx, long index, const uint8_t *record)
{
    (void)ctx;
    (void)index;
#ifdef CORE_COST
    const uint32_t start = COST_NOW();
#endif
    const int32_t n = com_receive_records(&com, record, 1, ticks);
#ifdef CORE_COST
    cost_com += cost_since(start);
#endif
    for (int32_t k = 0; k < n && k < 2; k++) {
        diagnose(&ticks[k]);
    }
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fputs("usage: core_ecu FRAMES (a file of ecu_diag/core/frames.py)\n", stderr);
        return 2;
    }
    com_init(&com, CORE_CALIBRATION.com.timeout_ticks);
    SYSTEM_INIT(&state);
#ifdef CORE_COST
    cost_start();
#endif
    int status = for_each_record("core_ecu", argv[1], on_record, NULL);
    if (status == 0) {
        if (com_flush(&com, &ticks[0]) == 1) {
            diagnose(&ticks[0]);
        }
        char *p = put(line, "health");
        for (int r = 0; r < COM_N_REFUSALS; r++) {
            *p++ = ' ';
            p = put_decimal(p, com.refused[r]);
        }
        const uint32_t counts[] = {com.timeouts, com.outages, com.ticks};
        for (size_t k = 0u; k < sizeof counts / sizeof counts[0]; k++) {
            *p++ = ' ';
            p = put_decimal(p, counts[k]);
        }
        *p++ = '\n';
        *p = '\0';
        fputs(line, stdout);
    }
    if (fflush(stdout) != 0) {
        status = 1;
    }
    return status;
}
