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

from typing import Any

import numba
import numpy as np

Params = dict[str, Any]

# every function a family's model defines: the family interface
FAMILIES: dict[str, tuple[str, ...]] = {
    "environment": ("conditions",),
    "driver": ("step",),
    "controller": ("step",),
    "engine": ("local_controller", "torque", "fuel_rate", "loss_power", "full_load_torque"),
    "fueltank": ("d_mass",),
    "clutch": ("slip_torque", "capacity"),
    "mechanicaljoin": ("torque", "w_em"),
    "gearbox": ("ratio", "inertia", "loss_torque", "output_torque"),
    "chassis": ("resistance", "brake_torque"),
    "buffer": ("local_controller", "open_circuit_voltage", "resistance", "d_soc",
               "d_temperature"),
    "electricmotor": ("local_controller", "power_electronics", "torque", "current",
                      "battery_current"),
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
    ``m.torque(ic, w)`` calls ``module.torque(P, ic, w)``, ``m.k_i`` reads and writes
    the parameter (a fault changes the plant's copy this way)."""

    def __init__(self, module, P: np.record, S: np.record | None = None):
        self.__dict__.update(module=module, P=P, S=S)

    def __getattr__(self, name: str):
        P = self.__dict__["P"]
        if name in P.dtype.names:
            v = P[name]
            return v.item() if np.ndim(v) == 0 else v
        fn = getattr(self.__dict__["module"], name)
        return lambda *args: fn(P, *args)

    def __setattr__(self, name: str, value) -> None:
        if name not in self.P.dtype.names:
            raise AttributeError(f"{self.module.__name__} has no parameter {name!r}")
        self.P[name] = value
