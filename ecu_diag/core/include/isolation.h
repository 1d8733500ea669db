/* Single-fault isolation (spec 4.5.1), as ecu_diag/isolation.py: the candidates are the
 * intersection of the fault sets of all alarmed tests; no alarm means no fault. Fault
 * sets are the bitmasks of the generated calibration (bit i for fault i of the system). */
#ifndef ISOLATION_H
#define ISOLATION_H

#include <stdint.h>

/* The candidate bitmask (0: no fault). alarmed: bit k set when test k alarms; masks:
 * the n_tests tests' fault sets (at most 32 are read); all_faults: every fault's bit. */
uint32_t isolation_candidates(uint32_t alarmed, const uint32_t *masks, int32_t n_tests,
                              uint32_t all_faults);

#endif
