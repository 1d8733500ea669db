/* Diagnosis system 1: ecu_diag/systems/system1.py, operation for operation. */
#include "system1.h"

#include "equations.h"
#include "truck_model.h"

/* the residuals' order, System1.reads' */
enum { T1 = 0, T2, T3, T4, N_RESIDUALS };

/* the generated residual arrays hold System 1's (a negative size does not compile) */
typedef char system1_residuals_fit[CORE_MAX_RESIDUALS >= N_RESIDUALS ? 1 : -1];

/* the model's values of a tick that its bounds use (the arguments of the Python's bounds) */
typedef struct {
    real_t T_em2;
    real_t w_em;
    real_t I_b;
    real_t E_oc;
    real_t U_b4;
} model_t;

/* the gears of the model: its ratios, as many as the generated table holds */
static int32_t n_gears_of(const core_model_t *md)
{
    return md->n_ratios < CORE_LEN_MODEL_RATIOS ? md->n_ratios : CORE_LEN_MODEL_RATIOS;
}

/* u_gb of a gear in 1 .. n_gears, else 0 */
static real_t ratio(const core_model_t *md, int32_t gear)
{
    return (gear >= 1 && gear <= n_gears_of(md)) ? md->ratios[gear - 1] : REAL_C(0.0);
}

void system1_init(system1_state_t *s)
{
    diag_init(&s->diag);
    s->Uf_c = (diag_filter_t){false, REAL_C(0.0)};
    s->Uf_s = (diag_filter_t){false, REAL_C(0.0)};
}

/* System1.bounds */
static void bounds(const core_calibration_t *cal, const real_t x[COM_N_VALUES], const model_t *m,
                   real_t b[N_RESIDUALS])
{
    const core_model_t *md = &cal->model;
    const core_model_bounds_t *d = &md->bounds;
    const real_t R_pack = cal->derived.R_pack;
    b[T1] = REAL_C(0.0);
    b[T2] = truck_model_em_torque_bound(m->T_em2, m->w_em, md->k_i, md->k_a, md->R_em, d->R_em,
                                        d->k_i, d->k_a);
    b[T3] = truck_model_battery_current_bound(x[COM_V_I_EM], m->w_em, m->I_b, m->E_oc, md->R_em,
                                              md->k_a, R_pack, d->R_em, d->k_a, d->R_i,
                                              md->U_batt_min);
    b[T4] = truck_model_power_balance_bound(x[COM_V_I_BATT], m->U_b4, md->k_i, R_pack, d->k_i,
                                            d->R_i);
}

void system1_residuals(const core_calibration_t *cal, system1_state_t *s,
                       const real_t values[COM_N_VALUES], diag_residuals_t *res)
{
    const core_model_t *md = &cal->model;
    const real_t *x = values;
    const real_t k_i = md->k_i, k_a = md->k_a, R = md->R_em;
    const real_t R_pack = cal->derived.R_pack;
    const int32_t n_table = md->n_soc_table < md->n_U_oc_table ? md->n_soc_table
                                                               : md->n_U_oc_table;
    const real_t Uf_c = diag_voltage_filter(&s->Uf_c, cal->derived.aU, x[COM_V_U_EM_CONTROL]);
    const real_t Uf_s = diag_voltage_filter(&s->Uf_s, cal->derived.aU, x[COM_V_U_EM]);
    const int32_t gear = diag_sampled_gear(&s->diag, x[COM_V_GEAR], md->n_ratios);
    const bool in_gear = 1 <= gear && gear <= md->n_ratios;
    model_t m;
    m.w_em = md->u_em * ratio(md, gear) * x[COM_V_W_GB];
    m.E_oc = (real_t)md->n_cells * truck_model_interp(x[COM_V_SOC_EST], md->soc_table,
                                                      md->U_oc_table, n_table);
    res->r[T1] = x[COM_V_U_EM_CONTROL] - x[COM_V_U_EM];
    m.T_em2 = eq_em_torque(Uf_c, m.w_em, k_i, k_a, cal->derived.inv_R_em);       /* (2.3) */
    res->r[T2] = x[COM_V_T_EM] - m.T_em2;
    const real_t U_f3 = eq_em_voltage(x[COM_V_I_EM], m.w_em, R, k_a);
    m.I_b = eq_battery_current(x[COM_V_I_EM] * core_fabs(U_f3), m.E_oc, R_pack, md->U_batt_min,
                               md->I_batt_max);
    res->r[T3] = m.I_b - x[COM_V_I_BATT];
    m.U_b4 = eq_battery_voltage(m.E_oc, R_pack, x[COM_V_I_BATT]);
    /* the power balance */
    res->r[T4] = x[COM_V_T_EM] * core_fabs(Uf_s) - x[COM_V_I_BATT] * m.U_b4 * k_i;
    res->valid[T1] = true;
    res->valid[T2] = in_gear;
    res->valid[T3] = in_gear;
    res->valid[T4] = core_fabs(x[COM_V_I_BATT]) <= cal->system1.I_batt_valid_max;
    real_t b[N_RESIDUALS] = {REAL_C(0.0), REAL_C(0.0), REAL_C(0.0), REAL_C(0.0)};
    if (cal->system1.common.robust) {
        bounds(cal, x, &m, b);
    }
    for (int32_t i = 0; i < CORE_MAX_RESIDUALS; i++) {
        if (i >= N_RESIDUALS) {
            res->r[i] = REAL_C(0.0);
            res->valid[i] = false;
        }
        res->bound[i] = i < N_RESIDUALS ? b[i] : REAL_C(0.0);
    }
    for (int32_t j = 0; j < CORE_MAX_EXONERATIONS; j++) {
        res->effect[j] = REAL_C(0.0);       /* System 1 exonerates nothing (no effects) */
    }
}

void system1_step(const core_calibration_t *cal, system1_state_t *s,
                  const real_t values[COM_N_VALUES], uint32_t usable, diag_outputs_t *out,
                  diag_report_t report, void *ctx)
{
    diag_residuals_t res;
    system1_residuals(cal, s, values, &res);
    diag_step(&cal->system1.common, &s->diag, &res, usable, out);
    if (report != NULL) {
        report(ctx, out);
    }
}
