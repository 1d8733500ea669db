/* The table lookup and the bounds: ecu_diag/truck_model.py, operation for operation. */
#include "truck_model.h"

real_t truck_model_interp(real_t x, const real_t *xs, const real_t *ys, int32_t n)
{
    if (n < 1) {
        return REAL_C(0.0);
    }
    if (x <= xs[0]) {
        return ys[0];
    }
    for (int32_t i = 1; i < n; i++) {
        if (x <= xs[i]) {
            /* xs increasing: the divisor is > 0 */
            return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
        }
    }
    return ys[n - 1];
}

real_t truck_model_battery_current_bound(real_t I_em, real_t w_em, real_t I_b, real_t E_oc,
                                         real_t R, real_t k_a, real_t R_pack, real_t d_R,
                                         real_t d_ka, real_t d_Ri, real_t U_min)
{
    const real_t dP = core_fabs(I_em) * (core_fabs(I_em) * R * d_R + core_fabs(w_em) * k_a * d_ka);
    const real_t U = E_oc - R_pack * I_b - R_pack * core_fabs(I_b);
    return (dP + I_b * I_b * R_pack * d_Ri) / (U > U_min ? U : U_min);
}

real_t truck_model_em_torque_bound(real_t T, real_t w_em, real_t k_i, real_t k_a, real_t R,
                                   real_t d_R, real_t d_ki, real_t d_ka)
{
    /* (2.3) T_em = k_i (U_filt - k_a w_em) / R_em at its worst corner */
    return (core_fabs(T) * (d_ki + d_R)
            + k_i * k_a * core_fabs(w_em) / R * d_ka * (REAL_C(1.0) + d_ki)) / (REAL_C(1.0) - d_R);
}

real_t truck_model_power_balance_bound(real_t I_b, real_t U_b, real_t k_i, real_t R_pack,
                                       real_t d_ki, real_t d_Ri)
{
    return k_i * (d_ki * core_fabs(I_b * U_b) + (REAL_C(1.0) + d_ki) * R_pack * d_Ri * I_b * I_b);
}

real_t truck_model_road_bound(const core_driveline_t *dl, real_t m, real_t d_m, real_t d_Cr,
                              real_t grade)
{
    /* m g ((1 + d_m)(C_r (1 + d_Cr) + grade) - C_r) r_w / (u_em u_final); u_em u_final > 0 */
    const real_t over = (REAL_C(1.0) + d_m) * (dl->C_r * (REAL_C(1.0) + d_Cr) + grade) - dl->C_r;
    return dl->u_em_u_f > REAL_C(0.0) ? m * dl->g * over * dl->r_w / dl->u_em_u_f : REAL_C(0.0);
}
