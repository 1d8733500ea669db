"""One interface per component family (spec 1.1, Chapter 2: every model of a family
uses the same input and output signals).

A model is a module. ``parameters(p)`` turns its parameter section into a record (a
numpy record of SI values and constants derived from them), and its equations are
functions compiled with numba (``kernel``) whose first argument is that record; a model
with discrete controller state also has ``state(...)`` and takes that record second.
Continuous plant states (speeds, SoC, filters, temperatures) belong to the concept,
whose solver calls the models' equations: compiled, a whole tick runs without the
interpreter. ``Model`` binds a module to its records for use from Python.
"""

from __future__ import annotations

import inspect
import math
from typing import Any

import numba
import numpy as np

Params = dict[str, Any]

# every function a family's model defines: the family interface. ``P`` is the model's
# parameter record; ``X`` the record of its own continuous states (``state(p)``), which
# the concept advances by ``step(P, X, h, ...)``, one explicit Euler step of length h.
#   engine:    local_controller(P, T_ice_req, w_ice_sens) -> cmd (its own command unit);
#              torque(P, X, cmd, w_ice) -> T_ice [N m] at the crank; fuel_rate(P, X, cmd,
#              w_ice) [kg/s]; loss_power(P, X, cmd, w_ice) [W], fuel power not at the crank;
#              full_load_torque(P, w_ice) [N m]; step(P, X, h, cmd, w_ice).
#              Records: J [kg m^2], H [J/kg], w_idle and w_max [rad/s], rho_fuel [kg/m^3].
#              state(p, w) gives the initial state record at shaft speed w [rad/s].
#   electricmotor, generator: local_controller(P, T_req, w_sens, U_batt_sens) -> U_control
#              [V]; power_electronics(P, U_control) -> U [V]; torque(P, X, U, w) [N m];
#              current(P, X, T) [A]; battery_current(P, X, I, U, E_oc, R_batt) -> the DC
#              current [A] drawn from a source E_oc - R_batt I_batt; voltage(P, X, U) -> the
#              voltage the machine sees [V]; no_load_speed(P, U_dc) [rad/s]; back_emf(P, w) -> the
#              U [V] at which it carries no current; step(P, X, h, U, w).
#              Records: J [kg m^2].
#   buffer:    local_controller(P, soc_est, I_batt_sens, dt) -> soc_est; open_circuit_voltage
#              (P, soc, T) [V]; resistance(P, soc, T) and charge_resistance(P, soc, T) [ohm], the
#              slope -dU/dI discharging and charging; terminal_voltage(P, soc, T, I) [V];
#              chemical_power(P, soc, T, I) [W] released by the store; d_soc(P, soc, T, I)
#              [1/s]; d_temperature(P, soc, T, I, T_amb) [K/s]. Records: SoC_init, U_max [V],
#              SoC_min and SoC_max, the window its BMS holds (contactor_opens).
#   chassis:   resistance(P, w_w, m, slope, rho_air) -> (T_drag, T_roll, T_slope) [N m];
#              brake_torque(P, T_brake_control, w_w) [N m]. Records: m_init, r_w, u_final.
FAMILIES: dict[str, tuple[str, ...]] = {
    "environment": ("conditions",),
    "driver": ("step",),
    "controller": ("step",),
    "engine": ("local_controller", "torque", "fuel_rate", "loss_power", "full_load_torque",
               "step", "state"),
    "fueltank": ("d_mass",),
    "clutch": ("slip_torque", "capacity"),
    "mechanicaljoin": ("torque", "w_em"),
    "gearbox": ("ratio", "inertia", "loss_torque", "output_torque"),
    "chassis": ("resistance", "brake_torque"),
    "buffer": ("local_controller", "open_circuit_voltage", "resistance", "charge_resistance",
               "terminal_voltage", "chemical_power", "d_soc", "d_temperature"),
    "electricmotor": ("local_controller", "power_electronics", "torque", "current",
                      "battery_current", "voltage", "no_load_speed", "back_emf", "step",
                      "state"),
    "generator": ("local_controller", "power_electronics", "torque", "current",
                  "battery_current", "voltage", "no_load_speed", "back_emf", "step",
                  "state"),
    "inertia": ("acceleration", "inertia"),
    "electricsplit": ("battery_current",),
}

# compiled once per machine and kept in __pycache__; results are bit for bit those of
# the same functions run by the interpreter, NUMBA_DISABLE_JIT=1 (no fast-math; squares
# are written x * x, since CPython's x ** 2 calls libm's pow)
kernel = numba.njit(cache=True)


@kernel
def interpolate(x, xs, ys):
    """Linear interpolation in the table (xs, ys), held constant beyond its ends."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = np.searchsorted(xs, x, side="right") - 1
    return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])


@kernel
def interpolate2(x, y, xs, ys, table):
    """Bilinear interpolation in ``table`` (len(xs) * len(ys) values, row-major: the row
    of xs[i] first), held constant beyond the grid's edges."""
    nx, ny = len(xs), len(ys)
    x = min(max(x, xs[0]), xs[nx - 1])
    y = min(max(y, ys[0]), ys[ny - 1])
    i = min(max(np.searchsorted(xs, x, side="right") - 1, 0), nx - 2) if nx > 1 else 0
    j = min(max(np.searchsorted(ys, y, side="right") - 1, 0), ny - 2) if ny > 1 else 0
    fx = (x - xs[i]) / (xs[i + 1] - xs[i]) if nx > 1 else 0.0
    fy = (y - ys[j]) / (ys[j + 1] - ys[j]) if ny > 1 else 0.0
    i1, j1 = (i + 1 if nx > 1 else i), (j + 1 if ny > 1 else j)
    a = table[i * ny + j] + (table[i * ny + j1] - table[i * ny + j]) * fy
    b = table[i1 * ny + j] + (table[i1 * ny + j1] - table[i1 * ny + j]) * fy
    return a + (b - a) * fx


@kernel
def dc_current(Pw, E_oc, R, U_min):
    """The current [A] that carries the power Pw [W] out of a source whose terminal
    voltage is U = E_oc - R I, floored at U_min [V]: R I^2 - E_oc I + Pw = 0, the root
    that tends to Pw / E_oc as R -> 0 (written without dividing by R); beyond the
    source's peak power E_oc^2 / 4R, its peak-power current."""
    if E_oc <= U_min:
        return Pw / U_min                # I = Pw / max{U_min, U}
    disc = E_oc * E_oc - 4.0 * R * Pw
    I = E_oc / (2.0 * R) if disc < 0.0 else 2.0 * Pw / (E_oc + math.sqrt(disc))
    if E_oc - R * I < U_min:
        return Pw / U_min
    return I


@kernel
def contactor_opens(P, soc, I_batt):
    """The battery management system's protection: it opens the pack's contactor when
    a current would take SoC out of its window [SoC_min, SoC_max] of the buffer's
    record ``P`` (I_batt > 0 discharges). The concept then keeps it open to the end of
    the run, as a BMS latches a protection trip until the next key cycle."""
    return (soc >= P.SoC_max and I_batt < 0.0) or (soc <= P.SoC_min and I_batt > 0.0)


NO_STATE = {"none": 0.0}     # the state record of a model without continuous states


def record(fields: dict[str, Any]) -> np.record:
    """A mutable numpy record of ``fields``: floats, ints (``int`` values) and float
    lists (fixed-length arrays). Compiled functions read and write it in place."""
    dtype = []
    for name, v in fields.items():
        if isinstance(v, (list, tuple, np.ndarray)):
            dtype.append((name, "f8", (len(v),)))
        elif isinstance(v, (bool, int, np.integer)):
            dtype.append((name, "i8"))
        else:
            dtype.append((name, "f8"))
    arr = np.zeros(1, dtype=dtype).view(np.recarray)   # fields as attributes, uncompiled too
    for name, v in fields.items():
        arr[0][name] = v
    return arr[0]


class Model:
    """A model module bound to its parameter record ``P`` (and state record ``S``):
    ``m.torque(ic, w)`` calls ``module.torque(P, ic, w)``, or ``module.torque(P, S, ic, w)``
    where the function takes the state record second; ``m.k_i`` reads and writes the
    parameter (a fault changes the plant's copy this way)."""

    def __init__(self, module, P: np.record, S: np.record | None = None):
        self.__dict__.update(module=module, P=P, S=S)

    def __getattr__(self, name: str):
        P, S = self.__dict__["P"], self.__dict__["S"]
        if name in P.dtype.names:
            v = P[name]
            return v.item() if np.ndim(v) == 0 else v
        fn = getattr(self.__dict__["module"], name)
        args = inspect.signature(getattr(fn, "py_func", fn)).parameters
        if S is not None and list(args)[1:2] in (["S"], ["X"]):
            return lambda *a: fn(P, S, *a)
        return lambda *a: fn(P, *a)

    def __setattr__(self, name: str, value) -> None:
        if name == "S":
            self.__dict__["S"] = value
            return
        if name not in self.P.dtype.names:
            raise AttributeError(f"{self.module.__name__} has no parameter {name!r}")
        self.P[name] = value
