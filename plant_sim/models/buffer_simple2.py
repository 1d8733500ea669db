"""buffer_simple2 (spec 2.5.2, 3.4, 3.12.3): n cells in series, U_oc(SoC) and R_i per
cell, SoC by current, lumped lithium temperature model with conduction cooling.
A short circuit (fault f_batt_sc) leaves a fraction of the cells in use."""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import Params, interpolate, kernel, record

FAMILY = "buffer"


def parameters(p: Params) -> np.record:
    return record({"n_physical": float(p["n_cells"]),
                   "n_cells": float(p["n_cells"]),          # cells in use
                   "capacity_As": p["cell_capacity"] * 3600.0,
                   "R_i": float(p["R_i"]),
                   "soc_table": [float(s) for s in p["soc_table"]],
                   "U_oc_table": [float(u) for u in p["U_oc_table"]],
                   "SoC_init": float(p["SoC_init"]),
                   "SoC_min": float(p["SoC_min"]), "SoC_max": float(p["SoC_max"]),
                   "U_max": p["n_cells"] * max(p["U_oc_table"]),
                   "mass": p["cell_mass"] * p["n_cells"],
                   "c_heat": float(p["c_heat"]), "kA_d": float(p["kA_d"])})


@kernel
def local_controller(P, soc_est, I_batt_sens, dt):
    """The battery controller's SoC estimate after one period of measured current."""
    return soc_est - I_batt_sens * dt / P.capacity_As    # SoC_est (3.12.3)


@kernel
def cell_voltage(P, soc):
    return interpolate(soc, P.soc_table, P.U_oc_table)


@kernel
def open_circuit_voltage(P, soc, T_batt):
    """Pack open-circuit voltage n * U_oc(SoC) [V]."""
    return P.n_cells * cell_voltage(P, soc)


@kernel
def resistance(P, soc, T_batt):
    """Pack inner resistance n * R_i [ohm]."""
    return P.n_cells * P.R_i


@kernel
def charge_resistance(P, soc, T_batt):
    """dU/dI while charging [ohm]: the same resistance."""
    return resistance(P, soc, T_batt)


@kernel
def terminal_voltage(P, soc, T_batt, I_batt):
    return open_circuit_voltage(P, soc, T_batt) - resistance(P, soc, T_batt) * I_batt  # 2.5.2


@kernel
def chemical_power(P, soc, T_batt, I_batt):
    """Power released by the cells [W]: U_oc I, since SoC follows the charge."""
    return open_circuit_voltage(P, soc, T_batt) * I_batt


@kernel
def d_soc(P, soc, T_batt, I_batt):
    return -I_batt / P.capacity_As                       # -I / (BattCap 3600)


@kernel
def d_temperature(P, soc, T_batt, I_batt, T_amb):
    P_loss = P.n_cells * P.R_i * I_batt * I_batt
    P_cool = P.kA_d * (T_batt - T_amb)                   # P = k A / d dT (3.4)
    return (P_loss - P_cool) / (P.mass * P.c_heat)       # (3.4): m_batt n c
