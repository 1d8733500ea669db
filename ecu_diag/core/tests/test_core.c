/* The C core's self-test, the same program on the host and on a target: the CRC's check
 * value, the alive counter, CUSUM and isolation cases, and the generated calibration's
 * invariants. Prints one line and exits 1 if a check fails. */
#include <stdio.h>

#include "calibration.h"
#include "equations.h"
#include "e2e.h"
#include "isolation.h"

#ifdef CORE_FLOAT32
#define REAL_NAME "float"
#else
#define REAL_NAME "double"
#endif

static int checks;
static int failures;

static void check(bool ok, const char *what)
{
    checks++;
    if (!ok) {
        failures++;
        printf("test_core: FAILED %s\n", what);
    }
}

static void test_e2e(void)
{
    static const uint8_t digits[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    check(e2e_crc8_sae_j1850(digits, 9u) == 0x4Bu, "CRC-8 SAE J1850 check value 0x4B");
    check(e2e_crc8_sae_j1850(digits, 0u) == 0x00u, "CRC of no bytes is 0xFF ^ 0xFF");
    /* the CRC's own byte, wherever it is, does not enter the frame's CRC */
    const uint8_t frame[10] = {0xA5u, '1', '2', '3', '4', '5', '6', '7', '8', '9'};
    check(e2e_frame_crc(frame, 10u, 0u) == 0x4Bu, "frame CRC skips its CRC byte at 0");
    const uint8_t frame_end[10] = {'1', '2', '3', '4', '5', '6', '7', '8', '9', 0x5Au};
    check(e2e_frame_crc(frame_end, 10u, 9u) == 0x4Bu, "frame CRC skips its CRC byte at 9");
    check(e2e_frame_crc(digits, 9u, 9u) == 0x4Bu, "a CRC index past the frame skips nothing");
    check(e2e_next_counter(0u) == 1u && e2e_next_counter(14u) == 15u, "counter counts up");
    check(e2e_next_counter(15u) == 0u, "counter wraps from 15 to 0");
}

static void test_cusum(void)
{
    check(eq_cusum_step(REAL_C(0.0), REAL_C(3.0), REAL_C(1.0)) == REAL_C(2.0), "CUSUM sums |r| - nu");
    check(eq_cusum_step(REAL_C(0.0), REAL_C(-3.0), REAL_C(1.0)) == REAL_C(2.0), "CUSUM takes |r|");
    check(eq_cusum_step(REAL_C(1.0), REAL_C(0.5), REAL_C(2.0)) == REAL_C(0.0), "CUSUM floors at 0");
    check(eq_cusum_step(REAL_C(5.0), REAL_C(0.0), REAL_C(1.0)) == REAL_C(4.0), "CUSUM decays by nu");
    real_t T = REAL_C(0.0);
    for (int i = 0; i < 8; i++) {
        T = eq_cusum_step(T, REAL_C(1.5), REAL_C(0.5));
    }
    check(T == REAL_C(8.0), "CUSUM over 8 ticks of 1.5 - 0.5");
}

static void test_isolation(void)
{
    /* three tests over four faults: {0, 1}, {1, 2}, {1, 3} */
    const uint32_t masks[3] = {0x3u, 0x6u, 0xAu};
    check(isolation_candidates(0u, masks, 3, 0xFu) == 0u, "no alarm: no fault");
    check(isolation_candidates(0x1u, masks, 3, 0xFu) == 0x3u, "one alarm: its fault set");
    check(isolation_candidates(0x3u, masks, 3, 0xFu) == 0x2u, "two alarms: the intersection");
    check(isolation_candidates(0x5u, masks, 3, 0xFu) == 0x2u, "tests 0 and 2 share fault 1");
    check(isolation_candidates(0x8u, masks, 3, 0xFu) == 0xFu, "an alarm past n_tests is no test's");
}

static void test_system(const core_system_t *s, const char *name)
{
    check(s->n_faults >= 1 && s->n_faults <= CORE_MAX_FAULTS, name);
    check(s->all_faults == (1u << (uint32_t)s->n_faults) - 1u, name);
    check(s->n_tests >= 1 && s->n_tests <= CORE_MAX_TESTS, name);
    for (int32_t k = 0; k < s->n_tests && k < CORE_MAX_TESTS; k++) {
        check(s->masks[k] != 0u && (s->masks[k] & ~s->all_faults) == 0u, name);
        check(s->tests[k].r_gain > REAL_C(0.0) && s->tests[k].r_gain <= REAL_C(1.0), name);
        /* a test alone alarmed gives exactly its fault set */
        check(isolation_candidates(1u << (uint32_t)k, s->masks, s->n_tests, s->all_faults)
              == s->masks[k], name);
    }
    check(s->robust || s->n_exoneration == 0, name);
    for (int32_t j = 0; j < s->n_exoneration && j < CORE_MAX_EXONERATIONS; j++) {
        const core_exoneration_t *e = &s->exoneration[j];
        check(e->test >= 0 && e->test < s->n_tests, name);
        check((s->masks[e->test] & e->fault_bit) != 0u, name);
    }
}

int main(void)
{
    test_e2e();
    test_cusum();
    test_isolation();
    test_system(&CORE_CALIBRATION.system1.common, "system1's calibration");
    test_system(&CORE_CALIBRATION.system2.common, "system2's calibration");
    test_system(&CORE_CALIBRATION.system3.common, "system3's calibration");
    printf("test_core (" REAL_NAME "): %d checks, %d failed\n", checks, failures);
    return failures == 0 ? 0 : 1;
}
