"""buffer_simple2 (spec 2.5.2, 3.4, 3.12.3): n cells in series, U_oc(SoC) and R_i per
cell, SoC by current, lumped lithium temperature model with conduction cooling.
A short circuit (fault f_batt_sc) leaves a fraction of the cells in use."""

from __future__ import annotations

import bisect

from plant_sim.models.base import Buffer, Params


class BufferSimple2(Buffer):
    def __init__(self, p: Params):
        self.n_physical = p["n_cells"]
        self.n_cells = float(p["n_cells"])
        self.capacity_As = p["cell_capacity"] * 3600.0
        self.R_i = p["R_i"]
        self._soc = list(p["soc_table"])
        self._uoc = list(p["U_oc_table"])
        self.SoC_init = p["SoC_init"]
        self.mass = p["cell_mass"] * p["n_cells"]
        self.c_heat = p["c_heat"]
        self.kA_d = p["kA_d"]

    def local_controller(self, soc_est: float, I_batt_sens: float, dt: float) -> float:
        return soc_est - I_batt_sens * dt / self.capacity_As    # SoC_est (3.12.3)

    def cell_voltage(self, soc: float) -> float:
        s, u = self._soc, self._uoc
        if soc <= s[0]:
            return u[0]
        if soc >= s[-1]:
            return u[-1]
        i = bisect.bisect_right(s, soc) - 1
        return u[i] + (u[i + 1] - u[i]) * (soc - s[i]) / (s[i + 1] - s[i])

    def open_circuit_voltage(self, soc: float) -> float:
        return self.n_cells * self.cell_voltage(soc)           # n U_oc(SoC)

    def resistance(self) -> float:
        return self.n_cells * self.R_i                          # n R_i

    def d_soc(self, I_batt: float) -> float:
        return -I_batt / self.capacity_As                       # -I / (BattCap 3600)

    def d_temperature(self, I_batt: float, T_batt: float, T_amb: float) -> float:
        P_loss = self.n_cells * self.R_i * I_batt * I_batt
        P_cool = self.kA_d * (T_batt - T_amb)                   # P = k A / d dT (3.4)
        return (P_loss - P_cool) / (self.mass * self.c_heat)    # (3.4): m_batt n c


MODEL = BufferSimple2
