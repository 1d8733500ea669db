/* The ECU's table lookup and the bounds of what the truck off its model puts into a
 * residual, as ecu_diag/truck_model.py. Each function takes the Python's arguments in its
 * order and does its floating-point operations in its order, so the double build gives
 * the Python's results. The spec's equations are in equations.h. */
#ifndef TRUCK_MODEL_H
#define TRUCK_MODEL_H

#include "calibration.h"
#include "core_types.h"

/* Linear interpolation in the table (xs[i], ys[i]), i < n, clamped at its ends; xs
 * increasing and n >= 1 (the calibration schema checks both; n < 1 gives 0). */
real_t truck_model_interp(real_t x, const real_t *xs, const real_t *ys, int32_t n);

/* How far I_batt = P / U can be from I_b with R, k_a and R_pack within (1 +- d) of the
 * model's, to first order: (dP + I^2 R_pack d_Ri) / max(U, U_min) [A]. */
real_t truck_model_battery_current_bound(real_t I_em, real_t w_em, real_t I_b, real_t E_oc,
                                         real_t R, real_t k_a, real_t R_pack, real_t d_R,
                                         real_t d_ka, real_t d_Ri, real_t U_min);

/* How far T_em of (2.3) can be from T with k_i, k_a and R_em within (1 +- d): the worst
 * corner [N m]. R > 0 and d_R <= 0.5 (schema). */
real_t truck_model_em_torque_bound(real_t T, real_t w_em, real_t k_i, real_t k_a, real_t R,
                                   real_t d_R, real_t d_ki, real_t d_ka);

/* How far k_i I_batt U_batt can be from the model's with k_i and R_pack within (1 +- d):
 * k_i (d_ki |I U| + (1 + d_ki) R_pack d_Ri I^2) [N m V]. */
real_t truck_model_power_balance_bound(real_t I_b, real_t U_b, real_t k_i, real_t R_pack,
                                       real_t d_ki, real_t d_Ri);

/* The most a road of |sin theta| <= grade and a truck of mass m (1 +- d_m) and rolling
 * resistance C_r (1 +- d_Cr) put into r~ of (4.2) besides m' w' [N m]. */
real_t truck_model_road_bound(const core_driveline_t *dl, real_t m, real_t d_m, real_t d_Cr,
                              real_t grade);

#endif
