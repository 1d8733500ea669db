"""The summary of a run (summary.json): tracking, fuel, SoC, energy balance, speed."""

from __future__ import annotations

import numpy as np

from plant_sim.energy import energy_balance
from plant_sim.simulator import RunResult


def summarize(r: RunResult, fuel_density: float) -> dict:
    err = (r["v_ref"] - r["v"]) * 3.6
    distance_km = float(r["distance"][-1]) / 1000.0
    fuel_kg = float(r["fuel_used"][-1])
    sim_time = float(r["time_s"][-1])
    sc = r.scenario
    return {
        "scenario": sc.name,
        "cycle": sc.cycle.name,
        "seed": sc.seed,
        "faults": [{"name": f.name, "start_s": f.start_s, "magnitude": f.magnitude}
                   for f in sc.faults],
        "sim_time_s": sim_time,
        "ticks": int(len(r.data)),
        "distance_km": distance_km,
        "fuel_kg": fuel_kg,
        "fuel_l_per_100km": (fuel_kg / fuel_density * 1000.0) / distance_km * 100.0
        if distance_km > 0 else None,
        "rms_speed_error_kmh": float(np.sqrt(np.mean(err ** 2))),
        "max_speed_error_kmh": float(np.max(np.abs(err))),
        "full_pedal_fraction": float(np.mean(r["acc"] >= 1.0)),
        "final_soc": float(r["SoC"][-1]),
        "min_soc": float(np.min(r["SoC"])),
        "max_soc": float(np.max(r["SoC"])),
        "energy_MJ": energy_balance(r.energy, *r.kinetic_energy),
        "wall_time_s": r.wall_time_s,
        "realtime_factor": sim_time / r.wall_time_s if r.wall_time_s > 0 else None,
    }
