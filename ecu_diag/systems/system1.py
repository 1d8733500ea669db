"""Diagnosis system 1 (spec 4.4.1, 4.5.1): sensors T_em, w_gb, I_batt, I_em, U_em.

T1  r = U_em_control - U_em_sens                                   (f_pe, f_U_em_sens)
T2  r = T_em_sens - T_em, T_em by (2.3) from U_filt = 1/(0.1 s + 1) U_em_control and
    w_em = u_em u_gb(gear) w_gb_sens; valid with a gear selected   (f_em_ki, f_em_R, f_pe)
T3  r = I_batt - I_batt_sens, I_batt = I_em |U_filt| / U_batt with U_filt = I_em R_em +
    w_em k_a and U_batt = n U_oc(SoC) - n R_i I_batt solved together (the algebraic
    loop of docs/readings.md, solved, not broken); SoC from the bus's SoC_est; valid in gear
                                                                   (f_em_R, f_batt_sc)
T4  r = T_em_sens |U_filt| - I_batt_sens U_batt k_i, U_filt = 1/(0.1 s + 1) U_em_sens,
    U_batt = n U_oc(SoC) - n R_i I_batt_sens; not valid when |I_batt_sens| > 290 A
                                                                   (f_em_ki, f_batt_sc, f_U_em_sens)
Robust (calibration `robust = true`): each test's CUSUM also absorbs its residual's bound
under the parameter bounds of model.bounds (``bounds``); T1 has no model parameter.
State (System1State): two filter states [V], range +-600 V, and the CUSUM quantities [0, inf).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ecu_diag.equations import battery_current, battery_voltage, em_torque, em_voltage
from ecu_diag.systems.base import DiagnosisSystem
from ecu_diag.systems.state import DiagState, Lowpass
from ecu_diag.truck_model import battery_current_bound, em_torque_bound, interp, power_balance_bound


@dataclass(slots=True)
class System1State:
    """system1_state_t: what every system keeps, and the (3.5) filters of U_em_control
    (T2) and of U_em_sens (T4) [V], each within its input's DBC range, +-600 V."""
    diag: DiagState
    Uf_c: Lowpass = field(default_factory=Lowpass)
    Uf_s: Lowpass = field(default_factory=Lowpass)


class System1(DiagnosisSystem):
    number = 1
    reads = {
        "T1": ("U_em_control", "U_em"),
        "T2": ("T_em", "U_em_control", "w_gb", "gear"),
        "T3": ("I_em", "w_gb", "gear", "I_batt", "SoC_est"),
        "T4": ("T_em", "U_em", "I_batt", "SoC_est"),
    }

    def __init__(self, calibration, signal_bit, dt):
        super().__init__(calibration, signal_bit, dt)
        self.I_valid = calibration["system1"]["I_batt_valid_max"]

    def init_state(self) -> System1State:
        return System1State(self.new_diag_state())

    def residuals(self, s, x, usable, res):
        c = self.c
        Uf_c = self.voltage_filter(s.Uf_c, x["U_em_control"])
        Uf_s = self.voltage_filter(s.Uf_s, x["U_em"])
        gear = self.sampled_gear(s.diag, x)
        in_gear = 1 <= gear <= c.n_gears
        w_em = c.u_em * c.ratio(gear) * x["w_gb"]
        E_oc = c.n_cells * interp(x["SoC_est"], c.soc_table, c.U_oc_table)
        T_em2 = em_torque(Uf_c, w_em, c.k_i, c.k_a, c.inv_R_em)
        U_f3 = em_voltage(x["I_em"], w_em, c.R_em, c.k_a)
        I_b = battery_current(x["I_em"] * abs(U_f3), E_oc, c.R_pack, c.U_min, c.I_max)
        U_b4 = battery_voltage(E_oc, c.R_pack, x["I_batt"])
        r, valid = res.r, res.valid
        r[0] = x["U_em_control"] - x["U_em"]
        r[1] = x["T_em"] - T_em2
        r[2] = I_b - x["I_batt"]
        r[3] = x["T_em"] * abs(Uf_s) - x["I_batt"] * U_b4 * c.k_i       # the power balance
        valid[0], valid[1], valid[2], valid[3] = True, in_gear, in_gear, abs(x["I_batt"]) <= self.I_valid
        if self.robust:
            self.bounds(res.bound, x, T_em2, w_em, I_b, E_oc, U_b4)

    def bounds(self, b, x, T_em2, w_em, I_b, E_oc, U_b4) -> None:
        """With k_i, k_a, R_em and R_i of the plant within (1 +- d) of the model's:
        T2, T_em = k_i (U - k_a w)/R at the corners: truck_model's em_torque_bound, exact;
        T3, I = P/U, P = I_em |I_em R + k_a w|, U = E - n R_i I: truck_model's
            battery_current_bound, to first order;
        T4, the power balance T U_f = k_i I U, which R_em and k_a do not enter:
            truck_model's power_balance_bound, exact. T1 has no model parameter."""
        c = self.c
        b[0] = 0.0
        b[1] = em_torque_bound(T_em2, w_em, c.k_i, c.k_a, c.R_em, c.d_R, c.d_ki, c.d_ka)
        b[2] = battery_current_bound(x["I_em"], w_em, I_b, E_oc, c.R_em, c.k_a, c.R_pack,
                                     c.d_R, c.d_ka, c.d_Ri, c.U_min)
        b[3] = power_balance_bound(x["I_batt"], U_b4, c.k_i, c.R_pack, c.d_ki, c.d_Ri)
