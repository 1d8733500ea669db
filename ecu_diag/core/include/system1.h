/* Diagnosis system 1 (spec 4.4.1, 4.5.1), as ecu_diag/systems/system1.py: sensors T_em,
 * w_gb, I_batt, I_em, U_em.
 *
 * T1  r = U_em_control - U_em_sens                                 (f_pe, f_U_em_sens)
 * T2  r = T_em_sens - T_em, T_em by (2.3) from U_filt = 1/(0.1 s + 1) U_em_control and
 *     w_em = u_em u_gb(gear) w_gb_sens; valid with a gear selected (f_em_ki, f_em_R, f_pe)
 * T3  r = I_batt - I_batt_sens, I_batt = I_em |U_f| / U_batt, U_f = I_em R_em + w_em k_a,
 *     U_batt = n U_oc(SoC) - n R_i I_batt solved together; valid in gear (f_em_R, f_batt_sc)
 * T4  r = T_em_sens |U_filt| - I_batt_sens U_batt k_i, U_filt = 1/(0.1 s + 1) U_em_sens,
 *     U_batt = n U_oc(SoC) - n R_i I_batt_sens; invalid when |I_batt_sens| > I_batt_valid_max
 *                                                         (f_em_ki, f_batt_sc, f_U_em_sens)
 * Robust (calibration robust = true): each test's CUSUM also absorbs its residual's bound
 * under model.bounds, by truck_model's bound functions; T1 has no model parameter.
 *
 * Each tick's floating-point operations are the Python's in its order, so the double
 * build gives its residuals, bounds and CUSUMs. The constants are the calibration's
 * (cal: CORE_CALIBRATION; model, system1 and derived.R_pack). */
#ifndef SYSTEM1_H
#define SYSTEM1_H

#include "calibration.h"
#include "com_plant.h"
#include "core_types.h"
#include "diagnosis.h"

/* The state, owned by the caller: what every system keeps (diag, see diagnosis.h) and
 * the two voltage filters, U_filt of U_em_control (T2) and of U_em_sens (T4) [V], each
 * within its input's DBC range, +-600 V. */
typedef struct {
    diag_state_t diag;
    diag_filter_t Uf_c;
    diag_filter_t Uf_s;
} system1_state_t;

/* System1.init_state. */
void system1_init(system1_state_t *s);

/* System1.residuals, and System1.bounds when cal->system1.common.robust: the tick's T1 .. T4
 * in res (values: the tick's, in com_plant.h's COM_V_ order). */
void system1_residuals(const core_calibration_t *cal, system1_state_t *s,
                       const real_t values[COM_N_VALUES], diag_residuals_t *res);

/* System1.step: the residuals, then diag_step; writes out and reports it (report(ctx,
 * out), once, when report is not NULL). usable: diag_usable(tick.timed_out). */
void system1_step(const core_calibration_t *cal, system1_state_t *s,
                  const real_t values[COM_N_VALUES], uint32_t usable, diag_outputs_t *out,
                  diag_report_t report, void *ctx);

#endif
