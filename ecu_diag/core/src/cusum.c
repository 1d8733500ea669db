/* CUSUM (spec 4.5.1): ecu_diag/cusum.py. */
#include "cusum.h"

real_t cusum_step(real_t T, real_t r, real_t nu)
{
    T = T + (r >= REAL_C(0.0) ? r : -r) - nu;
    return T > REAL_C(0.0) ? T : REAL_C(0.0);
}
