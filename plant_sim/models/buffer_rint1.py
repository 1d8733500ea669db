"""buffer_rint1 (spec 2.5.3): n cells in series, each a voltage source behind a
resistance (Figure 2.3) with U_oc and R_i maps over SoC and temperature, a charging
current reduced by the Coulombic efficiency C_eff, and (the spec's suggested extension)
a lumped temperature model.

I_eff = max(I, 0) + min(I, 0) C_eff, U = U_oc(SoC, T) - R_i(SoC, T) I_eff. The spec
prints SoC = int I_eff dt, without sign, initial value or capacity; read as
dSoC/dt = -I_eff / capacity from SoC_init, as 2.5.2 and 3.12.3 write it (I > 0
discharges). The spec's voltage drop uses I_eff too, and so does this model: on charge
the drop is R_i C_eff |I|. The cells store U_oc I_eff, so chemical_power - U I, the
loss, is R_i I^2 on discharge and U_oc (1 - C_eff) |I| + R_i C_eff I^2 on charge.

Temperature: the spec's maps have two temperatures, 0 and 25 degC, and CAPSim keeps T
constant; the spec prefers a temperature model and wider maps. Here T follows the lumped
model of buffer_simple2 (spec 3.4): all the loss heats the cells (m c per cell, n
cells), conduction k A / d (T - T_amb) cools them; no reversible (entropic) heat. The
maps span -20..45 degC (parameter file), held constant beyond their edges.

The battery controller integrates the measured current with the same Coulombic
efficiency, so with a perfect sensor its estimate follows SoC.

A short circuit (fault f_batt_sc) leaves a fraction of the cells in use (n_cells); the
heat capacity stays that of all the cells (n_physical).
"""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import Params, interpolate2, kernel, record

FAMILY = "buffer"


def parameters(p: Params) -> np.record:
    n = float(p["n_cells"])
    T, soc = [float(x) for x in p["T_table"]], [float(x) for x in p["soc_table"]]
    U_oc, R = [float(x) for x in p["U_oc_table"]], [float(x) for x in p["R_table"]]
    if p["cell_capacity"] <= 0.0 or p["cell_mass"] * p["c_heat"] <= 0.0 or n < 1.0:
        # dSoC/dt divides by the capacity, dT/dt by the heat capacity
        raise ValueError("buffer_rint1: n_cells must be at least 1, cell_capacity, "
                         "cell_mass and c_heat positive")
    if len(U_oc) != len(T) * len(soc) or len(R) != len(T) * len(soc):
        raise ValueError("buffer_rint1: U_oc_table and R_table need len(T_table) * "
                         "len(soc_table) values, one row of SoC values per temperature")
    return record({"n_physical": n,
                   "n_cells": n,                                  # cells in use
                   "capacity_As": p["cell_capacity"] * 3600.0,
                   "C_eff": float(p["C_eff"]),
                   "T_table": T, "soc_table": soc, "U_oc_table": U_oc, "R_table": R,
                   "SoC_init": float(p["SoC_init"]),
                   "SoC_min": float(p["SoC_min"]), "SoC_max": float(p["SoC_max"]),
                   "U_max": n * max(U_oc),
                   "mass": p["cell_mass"] * n,
                   "c_heat": float(p["c_heat"]), "kA_d": float(p["kA_d"])})


@kernel
def effective_current(P, I_batt):
    """I_eff [A]: the charging current reduced by the Coulombic efficiency (2.5.3)."""
    return max(I_batt, 0.0) + min(I_batt, 0.0) * P.C_eff


@kernel
def _d_soc(P, I_batt):
    return -effective_current(P, I_batt) / P.capacity_As        # SoC = int I_eff dt (2.5.3)


@kernel
def local_controller(P, soc_est, I_batt_sens, dt):
    """The battery controller's SoC estimate after one period of measured current."""
    return soc_est + _d_soc(P, I_batt_sens) * dt


@kernel
def open_circuit_voltage(P, soc, T_batt):
    """Pack open-circuit voltage n U_oc [V], U_oc = f_e(SoC, T) (2.5.3)."""
    return P.n_cells * interpolate2(T_batt, soc, P.T_table, P.soc_table, P.U_oc_table)


@kernel
def resistance(P, soc, T_batt):
    """Pack inner resistance n R_i [ohm], R_i = f_R(SoC, T) (2.5.3)."""
    return P.n_cells * interpolate2(T_batt, soc, P.T_table, P.soc_table, P.R_table)


@kernel
def charge_resistance(P, soc, T_batt):
    """dU/dI while charging [ohm]: R_i C_eff, since U = U_oc - R_i I_eff (2.5.3)."""
    return resistance(P, soc, T_batt) * P.C_eff


@kernel
def terminal_voltage(P, soc, T_batt, I_batt):
    # U = U_oc - R_i I_eff (2.5.3)
    return (open_circuit_voltage(P, soc, T_batt)
            - resistance(P, soc, T_batt) * effective_current(P, I_batt))


@kernel
def chemical_power(P, soc, T_batt, I_batt):
    """Power released by the cells [W]: U_oc I_eff, since SoC follows I_eff."""
    return open_circuit_voltage(P, soc, T_batt) * effective_current(P, I_batt)


@kernel
def d_soc(P, soc, T_batt, I_batt):
    return _d_soc(P, I_batt)


@kernel
def d_temperature(P, soc, T_batt, I_batt, T_amb):
    P_loss = (chemical_power(P, soc, T_batt, I_batt)
              - terminal_voltage(P, soc, T_batt, I_batt) * I_batt)   # all the loss heats
    P_cool = P.kA_d * (T_batt - T_amb)                   # P = k A / d dT (3.4)
    return (P_loss - P_cool) / (P.mass * P.c_heat)       # (3.4): m_batt n c
