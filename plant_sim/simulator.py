"""The plant simulator: environment, driver, controller and vehicle in 80 Hz ticks.

Each tick samples the sensors at t_k, runs driver, energy management and the local
controllers on the measured signals, holds their commands and integrates the
vehicle to t_k+1. ``step()`` advances one tick (for real-time pacing and the bus);
``run()`` goes to the end.
"""

from __future__ import annotations

import importlib
import time
from array import array
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from plant_sim import models
from plant_sim.faults import apply_fault
from plant_sim.scenario import Scenario
from plant_sim.sensors import SensorSet, SensorSpec, load_sensor_specs
from plant_sim.signals import TRUE_SIGNALS


@dataclass
class RunResult:
    scenario: Scenario
    names: list[str]
    data: np.ndarray          # one row per tick, columns in ``names`` order
    energy: dict[str, float]  # energy flows over the run [J]
    kinetic_energy: tuple[float, float]   # at start and end [J]
    wall_time_s: float

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]


# The sensors the plant's controllers read (driver and energy management, the local
# controllers): only these feed back into the truck's motion.
FEEDBACK = ("w_ice", "w_em", "U_batt_a", "I_batt")


def sensor_specs(scenario: Scenario) -> tuple[float, dict[str, SensorSpec]]:
    """Sample rate and sensors with the scenario's noise."""
    rate, specs = load_sensor_specs()
    for name, over in scenario.noise.items():
        specs[name] = replace(specs[name], **over)
    return rate, specs


def with_noise(result: RunResult, noise: dict[str, dict[str, float]]) -> RunResult:
    """The run ``result`` seen through sensors with ``noise`` instead of its scenario's.
    Only the sensors in FEEDBACK move the truck, so where the two noises differ only in
    others, the truck moves the same and those sensors' columns are measured again from
    the same noise streams: bit for bit the run with ``noise`` (tests/test_batch_codec.py).
    Anything else is refused."""
    sc = replace(result.scenario, noise=noise)
    rate, old = sensor_specs(result.scenario)
    _, new = sensor_specs(sc)
    changed = [n for n in new if new[n] != old[n]]
    if set(changed) & set(FEEDBACK):
        raise ValueError(f"the noise of {sorted(set(changed) & set(FEEDBACK))} moves the truck: "
                         "it needs a run of its own")
    sensors = SensorSet(new, rate, sc.seed)
    data = result.data.copy()
    t = np.arange(len(data)) / rate
    for n in changed:
        i = sensors.names.index(n)
        offset = np.zeros(len(data))
        for f in sc.faults:
            if f.name == new[n].fault:
                offset = np.where(f.start_s <= t + 1e-9, offset + f.magnitude, offset)
        y = result[new[n].signal]
        data[:, result.names.index(f"{n}_sens")] = sensors.run_of(i, y, offset)
    return RunResult(sc, result.names, data, result.energy, result.kinetic_energy,
                     result.wall_time_s)


class Simulator:
    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        p = scenario.parameters()
        rate, specs = sensor_specs(scenario)
        self.dt = 1.0 / rate
        self.n_ticks = int(round(scenario.duration_s * rate)) + 1
        self.substeps = int(p["solver"]["substeps"])
        concept = importlib.import_module(f"plant_sim.models.{p['concept']['model']}").MODEL
        self.vehicle = concept(p, scenario.cycle)
        veh = self.vehicle
        self.driver = models.create("driver", p["driver"]["model"], p["driver"],
                                    v_ref0=float(scenario.cycle.speed_mps[0]))
        self.controller = models.create("controller", p["controller"]["model"],
                                        p["controller"], engine=veh.engine,
                                        ratios=veh.gearbox.ratios,
                                        u_final=veh.chassis.u_final, u_em=veh.mj.u_em)
        self.sensors = SensorSet(specs, rate, scenario.seed)
        self.sensor_index = {n: i for i, n in enumerate(self.sensors.names)}
        self.pending = sorted(scenario.faults, key=lambda f: f.start_s)
        self.soc_est = veh.soc
        self.k = 0
        self.names = [n for n, _, _ in TRUE_SIGNALS] + [f"{n}_sens" for n in self.sensors.names]
        self.kinetic_energy_start = veh.kinetic_energy()

    @property
    def time_s(self) -> float:
        return self.k * self.dt

    @property
    def done(self) -> bool:
        return self.k >= self.n_ticks

    def step(self) -> tuple[float, ...]:
        """One 80 Hz tick: returns the tick's signals in ``self.names`` order."""
        veh, sen, idx, dt = self.vehicle, self.sensors, self.sensor_index, self.dt
        t = self.k * dt
        while self.pending and self.pending[0].start_s <= t + 1e-9:
            apply_fault(self.pending.pop(0), veh, sen)
        cond = veh.environment.conditions(t)
        s = veh.sense()
        true = {"w_ice": s.w_ice, "w_em": s.w_em, "w_gb": s.w_gb, "w_w": s.w_w,
                "T_em": s.T_em, "I_em": s.I_em, "I_batt": s.I_batt, "U_batt": s.U_batt}
        meas = [0.0] * len(sen.names)
        for i, sig in enumerate(sen.signals):
            if sig != "U_em":
                meas[i] = sen.measure(i, true[sig])
        w_ice_s, w_em_s = meas[idx["w_ice"]], meas[idx["w_em"]]      # FEEDBACK
        drv = self.driver.step(dt, cond.v_ref, s.v)
        ctl = self.controller.step(dt, drv, w_ice_s, self.soc_est)
        ice_controller = veh.engine.local_controller(ctl.T_ice_req, w_ice_s)
        U_ctrl = veh.em.local_controller(ctl.T_em_req, w_em_s, meas[idx["U_batt_a"]])
        U_em = veh.em.power_electronics(U_ctrl)
        for i, sig in enumerate(sen.signals):
            if sig == "U_em":
                meas[i] = sen.measure(i, U_em)
        soc_est = self.soc_est
        self.soc_est = veh.buffer.local_controller(soc_est, meas[idx["I_batt"]], dt)
        soc, T_batt, U_filt = veh.soc, veh.T_batt, veh.U_filt
        fuel_used = veh.fueltank.m_fuel_init - veh.m_fuel
        distance, locked0 = veh.distance, veh.locked
        veh.set_inputs(drv.gear, drv.clutch, ice_controller, U_em, ctl.T_brake_control,
                       cond.slope, cond.rho_air, cond.T_amb)
        veh.advance(dt, self.substeps)
        self.k += 1
        return (t, cond.v_ref, s.v, distance, cond.slope, drv.acc, drv.brake, drv.gear,
                drv.clutch, float(locked0), ctl.T_demand, ctl.T_ice_req, ctl.T_em_req,
                ctl.T_brake_control, ice_controller, U_ctrl, U_em, U_filt, veh.T_ice, s.T_em,
                veh.T_clutch, veh.T_brake, s.w_ice, s.w_em, s.w_gb, s.w_w, s.I_em, s.I_batt,
                s.U_batt, soc, soc_est, T_batt, veh.fuel_rate, fuel_used, *meas)

    def run(self, progress: Callable[[int, int], None] | None = None,
            on_tick: Callable[[int, tuple[float, ...]], None] | None = None) -> RunResult:
        """Run to the end; ``progress(done_ticks, total_ticks)`` is called now and then,
        ``on_tick(k, row)`` after every tick (to publish it)."""
        t0 = time.perf_counter()
        rows = array("d")            # 8 bytes a value, not a Python float object each
        every = max(1, self.n_ticks // 200)
        while not self.done:
            row = self.step()
            rows.extend(row)
            if on_tick:
                on_tick(self.k - 1, row)
            if progress and self.k % every == 0:
                progress(self.k, self.n_ticks)
        if progress:
            progress(self.n_ticks, self.n_ticks)
        data = np.frombuffer(rows, dtype=float).reshape(-1, len(self.names))
        return RunResult(self.scenario, self.names, data,
                         dict(self.vehicle.energy),
                         (self.kinetic_energy_start, self.vehicle.kinetic_energy()),
                         time.perf_counter() - t0)
