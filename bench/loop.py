"""One closed-loop run through the real frame path: plant, encode, virtual bus,
decode, ECU. Returns the ECU's per-tick outputs as arrays."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import can
import numpy as np

from ecu_diag.calibration import load_calibration
from ecu_diag.com import Com
from ecu_diag.ecu import Ecu
from plant_sim.publisher import Publisher
from plant_sim.scenario import Scenario
from plant_sim.simulator import Simulator
from truckbus.dbc import load_database

_channels = itertools.count()


@dataclass
class Trace:
    tick: np.ndarray          # ECU tick numbers
    r: np.ndarray             # residuals, ticks x tests
    T: np.ndarray             # CUSUM quantities
    valid: np.ndarray         # bool
    alarm: np.ndarray         # bool
    candidates: np.ndarray    # bitmask per tick
    gear: np.ndarray          # the gear each tick's nu was scheduled on
    test_names: list[str]
    faults: list[str]
    J: list[float]
    dt: float
    dtcs: list[dict]
    health: dict


def decoded_ticks(scenario: Scenario, on_row=None):
    """The plant's frames of a whole run, encoded and checked and decoded as the ECU's
    Com does, without a bus: (com, ticks). The ECU never feeds back into the plant, so
    one run serves any number of diagnosers. ``on_row(row)`` sees each plant tick."""
    db = load_database()
    sim = Simulator(scenario)
    pub = Publisher(db, sim.names, sim.sensors.names)
    com = Com(db, load_calibration()["com"]["timeout_ticks"])
    out = []
    while not sim.done:
        k = sim.k
        row = sim.step()
        if on_row is not None:
            on_row(sim.names, row)
        for f in pub.frames(k, row[0], row):
            out += com.receive(f)
    return com, out + com.flush()


def run_loop(scenario: Scenario, system: int, calibration: dict | None = None) -> Trace:
    db = load_database()
    cal = calibration or load_calibration()
    sim = Simulator(scenario)
    pub = Publisher(db, sim.names, sim.sensors.names)
    ecu = Ecu(db, cal, system)
    rows = []
    ecu.tick_listeners.append(lambda tick, out: rows.append((tick, out)))
    channel = f"evaluation-{next(_channels)}"
    with can.Bus(interface="virtual", channel=channel) as plant_bus, \
         can.Bus(interface="virtual", channel=channel) as ecu_bus:
        while not sim.done:
            k = sim.k
            row = sim.step()
            for f in pub.frames(k, row[0], row):
                plant_bus.send(f)
            while (msg := ecu_bus.recv(0)) is not None:
                for out in ecu.on_frame(msg):
                    ecu_bus.send(out)
        ecu.finish()
    d = ecu.diagnoser
    n = d.n_tests
    tick = np.array([t for t, _ in rows])
    get = lambda key: np.array([[o.tests[k][key] for k in range(n)] for _, o in rows])  # noqa: E731
    return Trace(tick, get("r"), get("T"), get("valid").astype(bool), get("alarm").astype(bool),
                 np.array([o.candidates for _, o in rows]), np.array([o.gear for _, o in rows]),
                 d.test_names, d.faults, d.J, ecu.dt,
                 ecu.dem.summary(ecu.dt), ecu.report()["health"])
