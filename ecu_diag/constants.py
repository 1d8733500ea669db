"""The ECU's model compiled once, from a checked calibration, into a constant record.

Every diagnosis system's step reads its constants here, reciprocals included, so that the
step divides only by data. The C core holds ``DERIVED`` of this record as
``CORE_CALIBRATION.derived``, generated from the record itself (``core.calibration_c``).
The rest it reads from ``CORE_CALIBRATION.model``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ecu_diag.driveline import Driveline
from ecu_diag.equations import filter_gain

# the fields the C core takes from this record as they are: what the step would otherwise
# compute from [model] on every tick
DERIVED = ("aU", "R_pack", "inv_R_em", "inv_k_a", "inv_R_pack", "inv_n_cells", "to_gb")


@dataclass(frozen=True, slots=True)
class Model:
    dt: float                      # the tick [s]
    k_i: float                     # (2.3) torque per current [N m/A]
    k_a: float                     # (2.3) voltage per speed [V s/rad]
    R_em: float                    # (2.3) the EM's resistance [ohm]
    inv_R_em: float                # 1 / R_em [1/ohm]
    inv_k_a: float                 # 1 / k_a [rad/(V s)]
    u_em: float                    # the EM's gear to the gearbox input [-]
    ratios: tuple[float, ...]      # u_gb of gears 1..n_gears [-]
    n_gears: int
    to_gb: tuple[float, ...]       # 1 / (u_em u_gb) of gears 0..n_gears, 0 for no gear [-]
    n_cells: int                   # the battery's cells in series [-]
    inv_n_cells: float             # 1 / n_cells [-]
    R_i: float                     # a cell's resistance [ohm]
    R_pack: float                  # n_cells R_i [ohm]
    inv_R_pack: float              # 1 / R_pack [1/ohm]
    soc_table: tuple[float, ...]   # SoC of the U_oc table [-]
    U_oc_table: tuple[float, ...]  # a cell's open-circuit voltage at soc_table [V]
    U_min: float                   # (2.4)'s max{0.1, U_batt} [V]
    I_max: float                   # (3.5)'s |I_batt| <= 300 A [A]
    C_batt: float                  # the battery's capacity [A s]
    aU: float                      # filter_gain(dt, tau_U): U_filt of (3.5) [-]
    # model.bounds: the plant's parameters within (1 +- d) of the model's [-]; 0 unless
    # the system is robust
    d_R: float
    d_ki: float
    d_ka: float
    d_Ri: float
    d_m: float
    d_Cr: float
    grade: float                   # the road's |sin theta| at most [-]
    driveline: Driveline           # the constants of (4.2) and (3.12.3)

    def ratio(self, gear: int) -> float:
        """u_gb of a gear in 1..n_gears, else 0."""
        return self.ratios[gear - 1] if 1 <= gear <= self.n_gears else 0.0


def compile_model(calibration: dict, dt: float, robust: bool) -> Model:
    """``calibration``: as load_calibration gives it (checked). ``robust``: whether the
    parameter bounds of model.bounds apply."""
    m = calibration["model"]
    bounds = m.get("bounds", {}) if robust else {}
    u_em, ratios = m["u_em"], tuple(float(u) for u in m["ratios"])
    R_pack = m["n_cells"] * m["R_i"]
    return Model(
        dt=dt, k_i=m["k_i"], k_a=m["k_a"], R_em=m["R_em"], inv_R_em=1.0 / m["R_em"],
        inv_k_a=1.0 / m["k_a"], u_em=u_em, ratios=ratios, n_gears=len(ratios),
        to_gb=(0.0,) + tuple(1.0 / (u_em * u) for u in ratios),
        n_cells=m["n_cells"], inv_n_cells=1.0 / m["n_cells"], R_i=m["R_i"], R_pack=R_pack,
        inv_R_pack=1.0 / R_pack, soc_table=tuple(m["soc_table"]), U_oc_table=tuple(m["U_oc_table"]),
        U_min=m["U_batt_min"], I_max=m["I_batt_max"], C_batt=m["C_batt"] * 3600.0,
        aU=filter_gain(dt, m["tau_U"]),
        d_R=bounds.get("R_em", 0.0), d_ki=bounds.get("k_i", 0.0), d_ka=bounds.get("k_a", 0.0),
        d_Ri=bounds.get("R_i", 0.0), d_m=bounds.get("m", 0.0), d_Cr=bounds.get("C_r", 0.0),
        grade=bounds.get("grade", 0.0), driveline=Driveline(m))
