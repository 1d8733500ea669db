/* The spec's equations: ecu_diag/equations.py, operation for operation. */
#include "equations.h"

/* Python's max(lo, min(hi, x)) */
static real_t clip(real_t x, real_t lo, real_t hi)
{
    const real_t y = x < hi ? x : hi;
    return y > lo ? y : lo;
}

/* Python's max(x, 0.0) */
static real_t non_negative(real_t x)
{
    return x < REAL_C(0.0) ? REAL_C(0.0) : x;
}

real_t eq_em_current(real_t U_filt, real_t w_em, real_t k_a, real_t inv_R_em)
{
    return (U_filt - k_a * w_em) * inv_R_em;
}

real_t eq_em_torque(real_t U_filt, real_t w_em, real_t k_i, real_t k_a, real_t inv_R_em)
{
    return k_i * eq_em_current(U_filt, w_em, k_a, inv_R_em);
}

real_t eq_em_voltage(real_t I_em, real_t w_em, real_t R_em, real_t k_a)
{
    return R_em * I_em + k_a * w_em;
}

real_t eq_em_speed(real_t U_filt, real_t I_em, real_t R_em, real_t inv_k_a)
{
    return (U_filt - R_em * I_em) * inv_k_a;
}

real_t eq_battery_current_of_em(real_t I_em, real_t U_filt, real_t U_batt, real_t U_min,
                                real_t I_max)
{
    const real_t U = U_batt > U_min ? U_batt : U_min;          /* Python's max(U_min, U) */
    const real_t I = U > REAL_C(0.0) ? I_em * core_fabs(U_filt) / U : REAL_C(0.0);
    return clip(I, -I_max, I_max);
}

real_t eq_em_current_of_battery(real_t I_batt, real_t U_batt, real_t U_filt_abs)
{
    return U_filt_abs > REAL_C(0.0) ? I_batt * U_batt / U_filt_abs : REAL_C(0.0);
}

real_t eq_battery_voltage(real_t E_oc, real_t R_pack, real_t I_batt)
{
    return E_oc - R_pack * I_batt;
}

real_t eq_battery_current_of_voltage(real_t E_oc, real_t U_batt, real_t inv_R_pack)
{
    return (E_oc - U_batt) * inv_R_pack;
}

real_t eq_battery_current(real_t P, real_t E_oc, real_t R, real_t U_min, real_t I_max)
{
    real_t I;
    if (E_oc <= U_min) {
        I = U_min > REAL_C(0.0) ? P / U_min : REAL_C(0.0);  /* (2.4): max{0.1, U_batt} */
    } else {
        const real_t disc = E_oc * E_oc - REAL_C(4.0) * R * P;
        /* no real root: the current of the largest power, E_oc / 2R; else the root near
         * P / E_oc, written so that E_oc + sqrt(disc) > 0 divides */
        I = disc < REAL_C(0.0) ? E_oc / (REAL_C(2.0) * R)
                               : REAL_C(2.0) * P / (E_oc + core_sqrt(disc));
    }
    return clip(I, -I_max, I_max);                       /* (3.5) */
}

real_t eq_lowpass(real_t y, real_t u, real_t gain)
{
    return y + gain * (u - y);
}

real_t eq_engine_torque(const core_driveline_t *dl, real_t ice_controller, real_t w_ice)
{
    const real_t fade = w_ice >= dl->w_stop ? REAL_C(1.0) : non_negative(w_ice) * dl->inv_w_stop;
    const real_t p_me0 = dl->fa + dl->fb * w_ice * w_ice + dl->p_me0g;
    return ice_controller * dl->k_fuel - p_me0 * fade * dl->k_friction;
}

real_t eq_fuel_rate(const core_driveline_t *dl, real_t ice_controller, real_t w_ice)
{
    return ice_controller * non_negative(w_ice) * dl->inv_four_pi_H;
}

real_t eq_wheel_torque_a(const core_driveline_t *dl, real_t u_gb, real_t m)
{
    /* (J_gb,tot + m r_w^2 / u_final^2) / u_em, J_gb,tot = J_side u_gb^2 */
    return dl->J_side_em * u_gb * u_gb + dl->c_mass * m;
}

real_t eq_wheel_torque_b(const core_driveline_t *dl, real_t u_gb, real_t m, real_t w_gb,
                         real_t w_ice, real_t T_ice, real_t T_em, real_t T_brake_control)
{
    const real_t w_w = w_gb * dl->inv_u_f;
    const real_t T_drag = dl->drag * w_w * core_fabs(w_w);
    const real_t lim = m * dl->roll;
    const real_t T_roll = clip(dl->k_roll * w_w, -lim, lim);
    const real_t T_brake = T_brake_control * clip(w_w * dl->inv_w_bf, REAL_C(-1.0), REAL_C(1.0));
    const real_t T_loss = dl->T_loss0 * clip(w_ice * dl->inv_w_lf, REAL_C(-1.0), REAL_C(1.0))
                          + dl->c_loss * w_ice;
    /* 1/eta when the torque flows back through the gearbox */
    const real_t eta = dl->u_em * T_em + T_ice > T_loss ? dl->eta : dl->inv_eta;
    return (T_drag + T_roll + T_brake) * dl->inv_u_em_u_f
           + u_gb * eta * ((T_loss - T_ice) * dl->inv_u_em - T_em);
}

real_t eq_road_torque(const core_driveline_t *dl, real_t m, real_t s)
{
    return m * s * dl->r_w * dl->inv_u_em_u_f;
}

real_t eq_road_inertia(const core_driveline_t *dl, real_t u_gb, real_t m, real_t k_pitch)
{
    /* J_gb,tot / u_em less the pitch's g k_pitch m r_w^2 / (u_final^2 u_em) */
    return dl->J_side_em * u_gb * u_gb - dl->c_mass * m * dl->g * k_pitch;
}

void eq_residual_filter_init(const core_residual_filter_t *rf, real_t x[2], real_t a,
                             real_t w_init, real_t b)
{
    x[0] = -rf->alpha * a * w_init;                  /* (4.7), assuming no fault */
    x[1] = b;
}

real_t eq_residual_filter_step(const core_residual_filter_t *rf, real_t x[2], real_t a,
                               real_t b, real_t w)
{
    const real_t r = x[0] + rf->alpha * a * w;       /* (4.6) */
    x[1] = eq_lowpass(x[1], b, rf->g);               /* F b */
    x[0] = rf->e * x[0] + (REAL_C(1.0) - rf->e) * (x[1] - rf->alpha * a * w);   /* (4.5) */
    return r;
}

real_t eq_root_discriminant(real_t h, real_t P, int32_t sign)
{
    return sign > 0 ? h * h + P : h * h - P;
}

real_t eq_em_current_root(real_t h, real_t disc, int32_t sign)
{
    const real_t root = core_sqrt(non_negative(disc));
    return sign > 0 ? -h + root : -h - root;
}

real_t eq_cusum_step(real_t T, real_t r, real_t nu)
{
    T = T + core_fabs(r) - nu;
    return T > REAL_C(0.0) ? T : REAL_C(0.0);
}
