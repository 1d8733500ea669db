/* The ECU's wheel-torque balance (4.2) and its residual filter (4.3)-(4.7), as
 * ecu_diag/driveline.py: Driveline's methods over its constants (core_driveline_t,
 * generated from the Python's own Driveline object: CORE_CALIBRATION.derived.driveline),
 * ResidualFilter over a real_t x[2] state and Validity over an int32 counter.
 *
 * r~ = a w_gb' + b; x = r - alpha a w_gb (4.4); x' = -alpha (x + alpha a w_gb) + alpha b,
 * r = x + alpha a w_gb (4.5)-(4.6), stepped exactly for inputs held over a tick; on
 * becoming valid x = -alpha a w_gb,lp (4.7). Each function does the Python's floating-point
 * operations in its order; it divides where the Python divides, by positive calibration
 * constants (schema), so the double build gives the Python's results. */
#ifndef DRIVELINE_H
#define DRIVELINE_H

#include "calibration.h"
#include "core_types.h"

/* a = (J_gb,tot + m r_w^2 / u_final^2) / u_em (4.2) [kg m^2] for gear 1..n_ratios (the
 * callers' "in gear"); outside that range the ratio is taken as 0. m [kg]. */
real_t driveline_a(const core_driveline_t *dl, int32_t gear, real_t m);

/* (3.12.3) engine torque from the fuel command [J] at w_ice [rad/s], friction fading at a
 * stop [N m]. */
real_t driveline_T_ice(const core_driveline_t *dl, real_t ice_controller, real_t w_ice);

/* Fuel mass flow [kg/s] of the fuel command [J] at w_ice [rad/s]. */
real_t driveline_fuel_rate(const core_driveline_t *dl, real_t ice_controller, real_t w_ice);

/* b of (4.2) [N m]: drag, roll and brake through the final gear, the gearbox loss and the
 * two torques through gear's ratio (1..n_ratios, else 0) and the efficiency of the
 * torque's direction. */
real_t driveline_b(const core_driveline_t *dl, int32_t gear, real_t m, real_t w_gb, real_t w_ice,
                   real_t T_ice, real_t T_em, real_t T_brake_control);

/* The most a road of |sin theta| <= grade and a truck of mass m (1 +- d_m) and rolling
 * resistance C_r (1 +- d_Cr) put into r~ besides m' w' [N m]. */
real_t driveline_road_bound(const core_driveline_t *dl, real_t m, real_t d_m, real_t d_Cr,
                            real_t grade);

/* (4.7) the state [x, b_f] on becoming valid: x = -alpha a w_init, b_f = b. State ranges:
 * x within +-(alpha a w_max + |b|max) [N m], b_f within |b|max [N m]. */
void driveline_residual_filter_init(const core_residual_filter_t *rf, real_t x[2], real_t a,
                                    real_t w_init, real_t b);

/* r at this tick's sampling instant by (4.6) from the state the ticks before left, then
 * the state over the tick by (4.5) with b held and through the input filter [N m]. */
real_t driveline_residual_filter_step(const core_residual_filter_t *rf, real_t x[2], real_t a,
                                      real_t b, real_t w);

/* Validity.step: the engaged-tick counter (range 0..delay + holdoff + 1), whether the
 * model is valid, whether it just became valid, whether the CUSUM may update. */
typedef struct {
    int32_t engaged;
    bool valid;
    bool start;
    bool update;
} driveline_validity_t;

driveline_validity_t driveline_validity_step(const core_validity_t *v, int32_t ticks_engaged,
                                             bool engaged);

#endif
