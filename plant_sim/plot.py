"""The run figure: speeds, the torque of each machine, the battery (voltage, current,
SoC) and the gear (where the concept has a gearbox) over time (spec Figures 3.2-3.3),
with each fault's start marked on every panel."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from plant_sim.simulator import RunResult  # noqa: E402


def plot_run(result: RunResult, path: Path) -> None:
    t = result["time_s"]
    gears = "gearbox" in result.scenario.parameters()    # the concept has gears to show
    rows = 5 if gears else 4
    fig, ax = plt.subplots(rows, 1, sharex=True, figsize=(12, 12.5 if gears else 11),
                           gridspec_kw={"height_ratios": [3, 3, 2.5, 2, 1.5][:rows]})
    ax[0].plot(t, result["v_ref"] * 3.6, label="reference", lw=1.0, color="0.5")
    ax[0].plot(t, result["v"] * 3.6, label="vehicle", lw=0.8, color="C0")
    ax[0].set_ylabel("speed [km/h]")
    ax[1].plot(t, result["T_ice"], label="T_ice", lw=0.6)
    ax[1].plot(t, result["T_em"], label="T_em", lw=0.6)
    if result["T_gen"].any():
        ax[1].plot(t, result["T_gen"], label="T_gen", lw=0.6)
    ax[1].plot(t, -result["T_brake"] / 100.0, label="-T_brake / 100", lw=0.6)
    ax[1].set_ylabel("torque [N m]")
    ax[2].plot(t, result["U_batt"], lw=0.6, color="C4", label="U_batt [V]")
    ax[2].set_ylabel("battery voltage [V]")
    current = ax[2].twinx()
    current.plot(t, result["I_batt"], lw=0.4, color="C1", alpha=0.7, label="I_batt [A]")
    current.set_ylabel("battery current [A], > 0 discharges")
    ax[3].plot(t, result["SoC"], lw=0.8, color="C2", label="SoC")
    ax[3].set_ylabel("SoC [-]")
    if gears:
        ax[4].step(t, result["gear"], lw=0.6, where="post", color="C3")
        ax[4].set_ylabel("gear")
    ax[-1].set_xlabel("time [s]")
    for f in result.scenario.faults:
        for a in ax:
            a.axvline(f.start_s, color="C3", lw=1.0, ls="--",
                      label=f"{f.name} {f.magnitude:g} at {f.start_s:g} s" if a is ax[0] else None)
    name = result.scenario.name
    vehicle = Path(result.scenario.vehicle_file or "truck").stem
    ax[0].set_title(f"{name}: {result.scenario.cycle.name}, {vehicle}, seed {result.scenario.seed}")
    for a, extra in ((ax[0], None), (ax[1], None), (ax[2], current), (ax[3], None)):
        handles, labels = a.get_legend_handles_labels()
        if extra is not None:
            more = extra.get_legend_handles_labels()
            handles, labels = handles + more[0], labels + more[1]
        a.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.08, 1.0), fontsize=8,
                 borderaxespad=0)
    for a in ax:
        a.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
