/* Start-up code of the core's images for the MPS2-AN386 board (Cortex-M4F), as QEMU's
 * mps2-an386 machine models it; the memory map is mps2_an386.ld's.
 *
 * The vector table (section .vectors, at 0x00000000) gives the initial stack pointer and
 * the reset handler. The reset handler enables the FPU (CP10 and CP11 full access in
 * CPACR) before any floating-point instruction runs, copies .data from its load address,
 * zeroes .bss, opens the semihosting console (newlib's initialise_monitor_handles), reads
 * the semihosting command line into argv, calls main and ends with exit(main's status),
 * which QEMU returns as its own exit status. Every other exception prints its name and
 * stops QEMU with a failure, so a fault never leaves QEMU running. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

/* the program: main(argc, argv) of the host build, the command line from semihosting; a
 * main(void) is called the same way (the AAPCS passes the arguments in r0 and r1, which it
 * does not read) */
int main(int argc, char **argv);
/* newlib's rdimon: opens stdin, stdout and stderr on the host's console */
void initialise_monitor_handles(void);

/* mps2_an386.ld */
extern uint32_t __data_load__[];
extern uint32_t __data_start__[];
extern uint32_t __data_end__[];
extern uint32_t __bss_start__[];
extern uint32_t __bss_end__[];
extern uint32_t __stack_top__[];

#define CPACR (*(volatile uint32_t *)0xE000ED88u)
#define CPACR_CP10_CP11_FULL (0xFu << 20)

/* ARM semihosting (the 32-bit interface: BKPT 0xAB on M-profile) */
#define SYS_WRITE0 0x04
#define SYS_GET_CMDLINE 0x15
#define SYS_EXIT 0x18
#define ADP_STOPPED_RUN_TIME_ERROR 0x20023u

#define CMDLINE_CHARS 256
#define MAX_ARGS 8

static intptr_t semihost(intptr_t op, const void *arg)
{
    register intptr_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static char cmdline[CMDLINE_CHARS];
static char *argv[MAX_ARGS + 1];

/* The words of the semihosting command line (QEMU: the -kernel file, then -append's
 * words; or the arg= values of -semihosting-config) as argv; argv[0] is "" when there is
 * no command line. */
static int arguments(void)
{
    struct {
        char *buffer;       /* cppcheck-suppress unusedStructMember ; read by the host */
        intptr_t length;    /* cppcheck-suppress unusedStructMember ; read by the host */
    } block = {cmdline, CMDLINE_CHARS};
    int argc = 0;
    if (semihost(SYS_GET_CMDLINE, &block) == 0) {
        cmdline[CMDLINE_CHARS - 1] = '\0';
        char *c = cmdline;
        while (argc < MAX_ARGS) {
            while (*c == ' ') {
                *c++ = '\0';
            }
            if (*c == '\0') {
                break;
            }
            argv[argc++] = c;
            while (*c != ' ' && *c != '\0') {
                c++;
            }
        }
    }
    if (argc == 0) {
        cmdline[0] = '\0';
        argv[argc++] = cmdline;
    }
    argv[argc] = NULL;
    return argc;
}

/* .data and .bss, word by word: the linker script aligns both to 4 bytes. The counts come
 * from the addresses, as the symbols mark the ends of sections, not C objects. */
static void __attribute__((noinline)) init_memory(void)
{
    const size_t n_data = ((uintptr_t)__data_end__ - (uintptr_t)__data_start__) / sizeof(uint32_t);
    for (size_t i = 0u; i < n_data; i++) {
        __data_start__[i] = __data_load__[i];
    }
    const size_t n_bss = ((uintptr_t)__bss_end__ - (uintptr_t)__bss_start__) / sizeof(uint32_t);
    for (size_t i = 0u; i < n_bss; i++) {
        __bss_start__[i] = 0u;
    }
}

/* the ELF entry point (mps2_an386.ld), so not static */
void __attribute__((noreturn)) reset_handler(void);

void reset_handler(void)
{
    CPACR |= CPACR_CP10_CP11_FULL;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    init_memory();
    initialise_monitor_handles();
    const int argc = arguments();
    exit(main(argc, argv));
}

static void __attribute__((noreturn)) stop(const char *message)
{
    semihost(SYS_WRITE0, message);
    for (;;) {
        semihost(SYS_EXIT, (const void *)ADP_STOPPED_RUN_TIME_ERROR);
    }
}

static void nmi_handler(void) { stop("startup: NMI\n"); }
static void hard_fault_handler(void) { stop("startup: HardFault\n"); }
static void mem_manage_handler(void) { stop("startup: MemManage fault\n"); }
static void bus_fault_handler(void) { stop("startup: BusFault\n"); }
static void usage_fault_handler(void) { stop("startup: UsageFault\n"); }
static void other_handler(void) { stop("startup: unexpected exception\n"); }

/* The Cortex-M vector table: the initial stack pointer, then the 15 system exceptions
 * (no interrupt is enabled, so no external vector is needed). */
typedef struct {
    const void *stack_top;         /* cppcheck-suppress unusedStructMember ; read by the core */
    void (*handler[15])(void);     /* cppcheck-suppress unusedStructMember ; read by the core */
} vector_table_t;

__attribute__((section(".vectors"), used)) static const vector_table_t vector_table = {
    __stack_top__,
    {
        reset_handler,
        nmi_handler,
        hard_fault_handler,
        mem_manage_handler,
        bus_fault_handler,
        usage_fault_handler,
        NULL, NULL, NULL, NULL,          /* reserved */
        other_handler,                   /* SVCall */
        other_handler,                   /* DebugMonitor */
        NULL,                            /* reserved */
        other_handler,                   /* PendSV */
        other_handler,                   /* SysTick */
    },
};
