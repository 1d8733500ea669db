/* CUSUM test quantity (spec 4.5.1), as ecu_diag/cusum.py: s = |r| - nu, g += s,
 * T = g - min g, kept as the recursion T = max(0, T + s). The alarm is T > J. */
#ifndef CUSUM_H
#define CUSUM_H

#include "core_types.h"

/* T after one valid tick with residual r and offset nu >= 0 [r's unit]. State range:
 * T in [0, T_max], T_max the largest sum a test reaches before its alarm latches. */
real_t cusum_step(real_t T, real_t r, real_t nu);

#endif
