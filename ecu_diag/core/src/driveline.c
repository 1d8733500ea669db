/* The wheel-torque balance (4.2) and its residual filter (4.3)-(4.7):
 * ecu_diag/driveline.py, operation for operation. */
#include "driveline.h"

static real_t clip(real_t lo, real_t hi, real_t x)
{
    /* max(lo, min(hi, x)) */
    const real_t y = x < hi ? x : hi;
    return y > lo ? y : lo;
}

static real_t non_negative(real_t x)
{
    /* max(x, 0.0) */
    return x < REAL_C(0.0) ? REAL_C(0.0) : x;
}

static real_t ratio(const core_driveline_t *dl, int32_t gear)
{
    return (gear >= 1 && gear <= dl->n_ratios) ? dl->ratios[gear - 1] : REAL_C(0.0);
}

real_t driveline_a(const core_driveline_t *dl, int32_t gear, real_t m)
{
    const real_t u = ratio(dl, gear);
    /* (4.2): (J_gb,tot + m r_w^2 / u_final^2) / u_em, J_gb,tot = J_side u_gb^2 */
    return (dl->J_side * u * u + m * dl->r_w_sq / dl->u_f_sq) / dl->u_em;
}

real_t driveline_T_ice(const core_driveline_t *dl, real_t ice_controller, real_t w_ice)
{
    /* (3.12.3) */
    const real_t fade = w_ice >= dl->w_stop ? REAL_C(1.0) : non_negative(w_ice) / dl->w_stop;
    const real_t p_me0 = dl->fa + dl->fb * w_ice * w_ice + dl->p_me0g;
    return (ice_controller * dl->eta_term / dl->V_d - p_me0 * fade) * dl->V_d / dl->four_pi;
}

real_t driveline_fuel_rate(const core_driveline_t *dl, real_t ice_controller, real_t w_ice)
{
    return ice_controller * non_negative(w_ice) / dl->four_pi_H;
}

real_t driveline_b(const core_driveline_t *dl, int32_t gear, real_t m, real_t w_gb, real_t w_ice,
                   real_t T_ice, real_t T_em, real_t T_brake_control)
{
    const real_t u = ratio(dl, gear);
    const real_t w_w = w_gb / dl->u_f;
    const real_t T_drag = dl->drag * w_w * core_fabs(w_w);
    const real_t lim = m * dl->roll;
    const real_t T_roll = clip(-lim, lim, dl->k_roll * w_w);
    const real_t T_brake = T_brake_control * clip(REAL_C(-1.0), REAL_C(1.0), w_w / dl->w_bf);
    const real_t fade = clip(REAL_C(-1.0), REAL_C(1.0), w_ice / dl->w_lf);
    const real_t T_loss = dl->T_loss0 * fade + dl->c_loss * w_ice;
    const real_t T_mj = dl->u_em * T_em + T_ice;
    /* 1/eta when the torque flows back through the gearbox */
    const real_t eta = T_mj > T_loss ? dl->eta : dl->inv_eta;
    return ((T_drag + T_roll + T_brake) / dl->u_em_u_f
            + u * eta * (T_loss - T_ice) / dl->u_em - u * eta * T_em);
}

real_t driveline_road_bound(const core_driveline_t *dl, real_t m, real_t d_m, real_t d_Cr,
                            real_t grade)
{
    /* m g ((1 + d_m)(C_r (1 + d_Cr) + grade) - C_r) r_w / (u_em u_final) */
    const real_t over = (REAL_C(1.0) + d_m) * (dl->C_r * (REAL_C(1.0) + d_Cr) + grade) - dl->C_r;
    return m * dl->g * over * dl->r_w / dl->u_em_u_f;
}

void driveline_residual_filter_init(const core_residual_filter_t *rf, real_t x[2], real_t a,
                                    real_t w_init, real_t b)
{
    x[0] = -rf->alpha * a * w_init;                  /* (4.7), assuming no fault */
    x[1] = b;
}

real_t driveline_residual_filter_step(const core_residual_filter_t *rf, real_t x[2], real_t a,
                                      real_t b, real_t w)
{
    const real_t al = rf->alpha;
    const real_t r = x[0] + al * a * w;              /* (4.6) */
    x[1] += rf->g * (b - x[1]);                      /* F b */
    x[0] = rf->e * x[0] + (REAL_C(1.0) - rf->e) * (x[1] - al * a * w);   /* (4.5) */
    return r;
}

driveline_validity_t driveline_validity_step(const core_validity_t *v, int32_t ticks_engaged,
                                             bool engaged)
{
    /* spec 4.5.2-4.5.3: min(ticks + 1, delay + holdoff + 1) while engaged, written so that
     * ticks + 1 cannot overflow */
    const int32_t cap = v->delay + v->holdoff + 1;
    driveline_validity_t out;
    out.engaged = engaged ? (ticks_engaged < cap ? ticks_engaged + 1 : cap) : 0;
    out.valid = engaged && out.engaged > v->delay;
    out.start = out.valid && !(ticks_engaged > v->delay);
    out.update = out.valid && out.engaged > v->delay + v->holdoff;
    return out;
}
