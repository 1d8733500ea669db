"""How closely could any driver follow a cycle with the truck's power?

A point mass (40 t plus fuel and rotating inertia, spec road loads) driven by an ideal
controller with no shift interruptions and the full power at every speed. Prints the
RMS and maximum speed error it cannot avoid: the floor under the driver's figures.
"""

from __future__ import annotations

import argparse

import numpy as np

from plant_sim.cycles import load_cycle
from plant_sim.params import load_parameter_file, values


def bound(cycle: str, power_w: float, m_eff: float, dt: float = 0.01) -> tuple[float, float]:
    p = values(load_parameter_file())
    ch = p["chassis"]
    c = load_cycle(cycle)
    t = np.arange(0.0, c.duration_s, dt)
    v_ref, _ = c.sample(t)
    a_ref = np.gradient(v_ref, dt)
    rho = 1.204
    v, err = 0.0, np.empty_like(t)
    F_max = p["engine"]["full_load_torque"][4] * p["gearbox"]["ratios"][0] * ch["u_final"] / ch["r_w"]
    for i in range(len(t)):
        F_res = ch["m_init"] * ch["g"] * ch["C_r"] + 0.5 * rho * ch["C_d"] * ch["A_f"] * v * v
        F = m_eff * (a_ref[i] + 2.0 * (v_ref[i] - v)) + F_res
        F = min(F, power_w / max(v, 0.5), F_max)
        v = max(0.0, v + (F - F_res) / m_eff * dt)
        err[i] = (v_ref[i] - v) * 3.6
    return float(np.sqrt(np.mean(err ** 2))), float(np.abs(err).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cycle", default="ftp75")
    args = ap.parse_args()
    m_eff = 41000.0     # 40 t plus rotating parts reflected to the wheels (about 2.5 %)
    for label, power in (("engine 515 kW + EM 33 kW, lossless", 548e3),
                         ("the same through the 0.975 gearbox", 548e3 * 0.975)):
        rms, mx = bound(args.cycle, power, m_eff)
        print(f"{args.cycle}, {label}: RMS {rms:.2f} km/h, max {mx:.2f} km/h")


if __name__ == "__main__":
    main()
