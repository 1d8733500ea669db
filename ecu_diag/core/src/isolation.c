/* Single-fault isolation (spec 4.5.1): ecu_diag/isolation.py. */
#include "isolation.h"

uint32_t isolation_candidates(uint32_t alarmed, const uint32_t *masks, int32_t n_tests,
                              uint32_t all_faults)
{
    if (alarmed == 0u) {
        return 0u;
    }
    uint32_t c = all_faults;
    for (int32_t k = 0; k < n_tests && k < 32; k++) {
        if (((alarmed >> (uint32_t)k) & 1u) != 0u) {
            c &= masks[k];
        }
    }
    return c;
}
