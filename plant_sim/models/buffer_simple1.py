"""buffer_simple1 (spec 2.5.1): the buffer as a voltage source behind a resistance
(Figure 2.3), the source voltage proportional to SoC, SoC by the integrated power.

The spec writes U = K_voltage SoC and SoC = SoC_init - 1/E_max int(R_i I^2 + u I) dt.
U is read as the source (open-circuit) voltage U_oc = K_voltage SoC, and u as the
terminal voltage U_oc - R_i I; then R_i I^2 + u I = U_oc I, so SoC is the fraction of
E_max still stored and the power the store releases is U_oc I. The voltage being
proportional to SoC, the spec takes the model for a supercapacitor; as written SoC is
the stored energy over E_max, where a real capacitor's energy goes with U^2, and the
spec's law is kept. The terminal voltage is not clipped at zero (the concept does that),
so chemical_power - terminal_voltage * I = R_i I^2 exactly.

The spec gives no thermal model: d_temperature is 0 and T is not used.

The battery controller's estimate: its only measurement is I_batt_sens, so it
integrates the measured current through its own model of the source voltage,
K_voltage SoC_est: d SoC_est = -K_voltage SoC_est I_batt_sens dt / E_max, the spec's
power integral with the measured current (with a perfect sensor it follows SoC).

Parameters are those of the whole pack; n_cells series cells carry them so that a short
circuit (fault f_batt_sc, fewer cells in use) lowers the voltage, the resistance and the
energy in proportion, while dSoC/dt, a ratio of the two, is unchanged.
"""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import Params, kernel, record

FAMILY = "buffer"


def parameters(p: Params) -> np.record:
    n = float(p["n_cells"])
    if n < 1.0 or p["E_max"] <= 0.0:      # dSoC/dt divides by E_max per cell
        raise ValueError("buffer_simple1: n_cells must be at least 1 and E_max positive")
    return record({"n_physical": n,
                   "n_cells": n,                                  # cells in use
                   "K_cell": p["K_voltage"] / n,                  # V per cell at SoC = 1
                   "E_cell": p["E_max"] / n,                      # J per cell at SoC = 1
                   "R_cell": p["R_i"] / n,
                   "SoC_init": float(p["SoC_init"]),
                   "SoC_min": float(p["SoC_min"]), "SoC_max": float(p["SoC_max"]),
                   "U_max": float(p["K_voltage"])})               # U_oc at SoC = 1


@kernel
def _cell_voltage(P, soc):
    return P.K_cell * soc                                 # U = K_voltage SoC (2.5.1)


@kernel
def _d_soc(P, soc, I_batt):
    # SoC' = -(R_i I^2 + u I) / E_max = -U I / E_max (2.5.1), per cell: n cancels
    return -_cell_voltage(P, soc) * I_batt / P.E_cell


@kernel
def local_controller(P, soc_est, I_batt_sens, dt):
    """The battery controller's SoC estimate after one period of measured current."""
    return soc_est + _d_soc(P, soc_est, I_batt_sens) * dt


@kernel
def open_circuit_voltage(P, soc, T_batt):
    """Source voltage U = K_voltage SoC [V]."""
    return P.n_cells * _cell_voltage(P, soc)


@kernel
def resistance(P, soc, T_batt):
    """Inner resistance R_i [ohm]."""
    return P.n_cells * P.R_cell


@kernel
def charge_resistance(P, soc, T_batt):
    """dU/dI while charging [ohm]: the same resistance."""
    return resistance(P, soc, T_batt)


@kernel
def terminal_voltage(P, soc, T_batt, I_batt):
    """u = U - R_i I [V] (Figure 2.3)."""
    return open_circuit_voltage(P, soc, T_batt) - resistance(P, soc, T_batt) * I_batt


@kernel
def chemical_power(P, soc, T_batt, I_batt):
    """Power released by the store [W]: R_i I^2 + u I = U I (2.5.1)."""
    return open_circuit_voltage(P, soc, T_batt) * I_batt


@kernel
def d_soc(P, soc, T_batt, I_batt):
    return _d_soc(P, soc, I_batt)


@kernel
def d_temperature(P, soc, T_batt, I_batt, T_amb):
    """No thermal model in spec 2.5.1: the temperature does not change."""
    return 0.0
