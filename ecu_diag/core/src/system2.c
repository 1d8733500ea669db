/* Diagnosis system 2: ecu_diag/systems/system2.py (and the dynamic tests' helpers of
 * systems/base.py), operation for operation. */
#include "system2.h"

#include <string.h>

#include "dynamic.h"
#include "equations.h"
#include "truck_model.h"

/* the residuals' order, System2.reads' */
enum { T1 = 0, T2, T3, T4, T5, N_RESIDUALS };

/* the generated residual arrays hold System 2's (a negative size does not compile) */
typedef char system2_residuals_fit[CORE_MAX_RESIDUALS >= N_RESIDUALS ? 1 : -1];

/* the values of a tick its bounds use (the arguments of the Python's bounds) */
typedef struct {
    real_t w_em;
    real_t I_b2;
    real_t E_oc;
    bool dyn;           /* the dynamic model was valid */
    bool start;
    real_t u_gb;
    real_t m;
    real_t T_em3;
    real_t U_b;
    real_t Uf;
} model_t;

void system2_init(system2_state_t *s)
{
    diag_init(&s->diag);
    s->Uf_c = (diag_filter_t){false, REAL_C(0.0)};
    s->Uf_s = (diag_filter_t){false, REAL_C(0.0)};
    dyn_zero(s->x3);
    dyn_zero(s->x4);
    s->engaged = 0;
    dyn_speed_init(&s->w);
    s->fuel = REAL_C(0.0);
    dyn_zero(s->x_mass);
    dyn_zero(s->B3);
    dyn_zero(s->B4);
}

/* System2.bounds */
static void bounds(const core_calibration_t *cal, system2_state_t *s,
                   const real_t x[COM_N_VALUES], const model_t *m, real_t b[N_RESIDUALS])
{
    const core_model_t *md = &cal->model;
    const core_model_bounds_t *d = &md->bounds;
    const core_driveline_t *dl = &cal->derived.driveline;
    const core_residual_filter_t *rf = &cal->system2.dynamic.rf;
    const real_t R = md->R_em, k_a = md->k_a, k_i = md->k_i;
    const real_t R_pack = cal->derived.R_pack;
    b[T1] = REAL_C(0.0);
    b[T2] = truck_model_battery_current_bound(x[COM_V_I_EM], m->w_em, m->I_b2, m->E_oc, R, k_a,
                                              R_pack, d->R_em, d->k_a, d->R_i, md->U_batt_min);
    b[T5] = core_fabs(x[COM_V_I_EM]) * R * d->R_em + core_fabs(m->w_em) * k_a * d->k_a;
    b[T3] = REAL_C(0.0);
    b[T4] = REAL_C(0.0);
    if (m->dyn) {
        const real_t road = dyn_road_bound(cal, rf, s->x_mass, m->start, m->m, &s->w);
        const real_t to_b = m->u_gb * dl->inv_eta;
        const real_t e3 = truck_model_em_torque_bound(m->T_em3, m->w_em, k_i, k_a, R, d->R_em,
                                                      d->k_i, d->k_a);
        const real_t p4 = truck_model_power_balance_bound(x[COM_V_I_BATT], m->U_b, k_i, R_pack,
                                                          d->k_i, d->R_i);
        /* Uf >= min(U_filt_min, 1 V) > 0 */
        const real_t e4 = m->Uf > REAL_C(0.0) ? p4 / m->Uf : REAL_C(0.0);
        b[T3] = road + dyn_filtered_bound(rf, s->B3, m->start, to_b * e3);
        b[T4] = road + dyn_filtered_bound(rf, s->B4, m->start, to_b * e4);
    }
}

/* whether fault_bit is the system's fault named name */
static bool is_fault(const core_system_t *sys, uint32_t fault_bit, const char *name)
{
    for (int32_t i = 0; i < sys->n_faults && i < CORE_MAX_FAULTS; i++) {
        if (fault_bit == (1U << (uint32_t)i)) {
            return sys->faults[i] != NULL && strcmp(sys->faults[i], name) == 0;
        }
    }
    return false;
}

/* System2.fault_effect: T5's change for f_U_em_sens of size V, else (f_em_R) for R_em
 * times size */
static real_t fault_effect(const core_calibration_t *cal, const core_exoneration_t *e,
                           const real_t x[COM_N_VALUES])
{
    if (is_fault(&cal->system2.common, e->fault_bit, "f_U_em_sens")) {
        return e->size;
    }
    return (e->size - REAL_C(1.0)) * cal->model.R_em * x[COM_V_I_EM];
}

void system2_residuals(const core_calibration_t *cal, system2_state_t *s,
                       const real_t values[COM_N_VALUES], uint32_t usable, diag_residuals_t *res)
{
    const core_model_t *md = &cal->model;
    const core_dynamic_t *dy = &cal->system2.dynamic;
    const core_driveline_t *dl = &cal->derived.driveline;
    const core_system_t *sys = &cal->system2.common;
    const real_t *x = values;
    const real_t k_i = md->k_i, k_a = md->k_a, R = md->R_em;
    const real_t R_pack = cal->derived.R_pack;
    const int32_t n_table = md->n_soc_table < md->n_U_oc_table ? md->n_soc_table
                                                               : md->n_U_oc_table;
    const int32_t n_gears = md->n_ratios < CORE_LEN_MODEL_RATIOS ? md->n_ratios
                                                                 : CORE_LEN_MODEL_RATIOS;
    const real_t Uf_c = diag_voltage_filter(&s->Uf_c, cal->derived.aU, x[COM_V_U_EM_CONTROL]);
    const real_t Uf_s = diag_voltage_filter(&s->Uf_s, cal->derived.aU, x[COM_V_U_EM]);
    dyn_speed_filters(dy, &s->w, x[COM_V_W_GB]);
    const int32_t gear = diag_sampled_gear(&s->diag, x[COM_V_GEAR], md->n_ratios);
    const bool in_gear = 1 <= gear && gear <= md->n_ratios;
    model_t m;
    m.u_gb = (in_gear && gear <= n_gears) ? md->ratios[gear - 1] : REAL_C(0.0);
    const real_t w_gb = x[COM_V_W_GB];
    m.w_em = md->u_em * m.u_gb * w_gb;
    m.E_oc = (real_t)md->n_cells * truck_model_interp(x[COM_V_SOC_EST], md->soc_table,
                                                      md->U_oc_table, n_table);
    s->fuel += eq_fuel_rate(dl, x[COM_V_ICE_CONTROLLER], x[COM_V_W_ICE]) * cal->com.tick_period;
    m.m = dl->m0 - s->fuel;

    res->r[T1] = x[COM_V_U_EM_CONTROL] - x[COM_V_U_EM];
    const real_t U_f2 = eq_em_voltage(x[COM_V_I_EM], m.w_em, R, k_a);
    m.I_b2 = eq_battery_current(x[COM_V_I_EM] * core_fabs(U_f2), m.E_oc, R_pack, md->U_batt_min,
                                md->I_batt_max);
    res->r[T2] = x[COM_V_I_BATT] - m.I_b2;
    res->r[T5] = Uf_s - U_f2;

    const bool engaged = in_gear && x[COM_V_CLUTCH] >= REAL_C(0.5)
                         && (dyn_needs(sys, T3, T4) & ~usable) == 0U;
    const dyn_validity_t v = dyn_validity_step(&dy->validity, s->engaged, engaged);
    s->engaged = v.engaged;
    res->r[T3] = REAL_C(0.0);
    res->r[T4] = REAL_C(0.0);
    const bool ok4 = core_fabs(Uf_s) >= dy->U_filt_min;
    m.dyn = false;
    m.start = v.start;
    m.T_em3 = REAL_C(0.0);
    m.U_b = REAL_C(0.0);
    m.Uf = REAL_C(1.0);
    if (v.valid) {
        const real_t a = eq_wheel_torque_a(dl, m.u_gb, m.m);
        const real_t T_ice = eq_engine_torque(dl, x[COM_V_ICE_CONTROLLER], x[COM_V_W_ICE]);
        m.T_em3 = eq_em_torque(Uf_c, m.w_em, k_i, k_a, cal->derived.inv_R_em);     /* (2.3) */
        const real_t b3 = eq_wheel_torque_b(dl, m.u_gb, m.m, w_gb, x[COM_V_W_ICE], T_ice, m.T_em3,
                                            x[COM_V_T_BRAKE_CONTROL]);
        m.U_b = eq_battery_voltage(m.E_oc, R_pack, x[COM_V_I_BATT]);
        m.Uf = ok4 ? core_fabs(Uf_s) : REAL_C(1.0);      /* 1 V instead of |U_filt| below */
        const real_t T_em4 = k_i * eq_em_current_of_battery(x[COM_V_I_BATT], m.U_b, m.Uf);
        const real_t b4 = eq_wheel_torque_b(dl, m.u_gb, m.m, w_gb, x[COM_V_W_ICE], T_ice, T_em4,
                                            x[COM_V_T_BRAKE_CONTROL]);
        if (v.start) {
            eq_residual_filter_init(&dy->rf, s->x3, a, s->w.w_lp, b3);
            eq_residual_filter_init(&dy->rf, s->x4, a, s->w.w_lp, b4);
        }
        res->r[T3] = eq_residual_filter_step(&dy->rf, s->x3, a, b3, s->w.w_in);
        res->r[T4] = eq_residual_filter_step(&dy->rf, s->x4, a, b4, s->w.w_in);
        m.dyn = true;
    }
    res->valid[T1] = true;
    res->valid[T2] = in_gear;
    res->valid[T3] = v.update;
    res->valid[T4] = v.update && ok4;
    res->valid[T5] = in_gear;

    real_t b[N_RESIDUALS] = {REAL_C(0.0), REAL_C(0.0), REAL_C(0.0), REAL_C(0.0), REAL_C(0.0)};
    if (sys->robust) {
        bounds(cal, s, x, &m, b);
    }
    for (int32_t i = 0; i < CORE_MAX_RESIDUALS; i++) {
        if (i >= N_RESIDUALS) {
            res->r[i] = REAL_C(0.0);
            res->valid[i] = false;
        }
        res->bound[i] = i < N_RESIDUALS ? b[i] : REAL_C(0.0);
    }
    for (int32_t j = 0; j < CORE_MAX_EXONERATIONS; j++) {
        res->effect[j] = j < sys->n_exoneration ? fault_effect(cal, &sys->exoneration[j], x)
                                                : REAL_C(0.0);
    }
}

void system2_step(const core_calibration_t *cal, system2_state_t *s,
                  const real_t values[COM_N_VALUES], uint32_t usable, diag_outputs_t *out,
                  diag_report_t report, void *ctx)
{
    diag_residuals_t res;
    system2_residuals(cal, s, values, usable, &res);
    diag_step(&cal->system2.common, &s->diag, &res, usable, out);
    if (report != NULL) {
        report(ctx, out);
    }
}
