"""Figures of one run like the spec's Figures 4.7-4.9 and 4.29 (possible fault modes
over time, residuals, normalised test quantities with the threshold, valid flags), the
delay CDFs and the detectability curves of an evaluation."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


# the times a diagnostician looks for first, as vertical lines on every panel
MARKS = (("fault", "C3", "-"), ("detected", "C1", "--"), ("isolated", "C2", "--"),
         ("DTC set", "C4", ":"), ("DTC confirmed", "k", ":"))


def run_marks(row: dict, dtcs: list[dict]) -> dict[str, float]:
    """The times of MARKS in one run, from its evaluation row (bench.summary.summarize)
    and its DTCs' events: those the run reached."""
    fault = row.get("fault")
    times = {"fault": row.get("fault_time_s"), "detected": row.get("detection_time_s"),
             "isolated": row.get("isolation_time_s") or row.get("first_isolation_time_s")}
    for d in dtcs:
        if d["name"] == fault:
            for e in d["events"]:
                what = {"set": "DTC set", "confirmed": "DTC confirmed"}.get(e["event"])
                if what and what not in times:
                    times[what] = e["time_s"]
    return {k: v for k, v in times.items() if v is not None}


def plot_trace(tr, path: Path, title: str, row: dict | None = None,
               units: dict[str, str] | None = None) -> None:
    """A run's diagnosis: candidates with the injected fault marked, residuals in their
    units, T/J against the threshold, valid flags; the fault time, detection, isolation
    and the DTC's set and confirmation times as lines on every panel, the legends beside
    the axes."""
    t = tr.tick * tr.dt
    n = len(tr.test_names)
    units = units or {}
    true = (row or {}).get("fault")
    fig, ax = plt.subplots(4, 1, sharex=True, figsize=(13, 11),
                           gridspec_kw={"height_ratios": [2, 3, 3, 1.5]})
    for i, f in enumerate(tr.faults):
        on = (tr.candidates >> i) & 1
        ax[0].fill_between(t, i - 0.4 * on, i + 0.4 * on, step="post", lw=0,
                           color="C3" if f == true else "C0")
    ax[0].set_yticks(range(len(tr.faults)),
                     [f"{f}  (injected)" if f == true else f for f in tr.faults])
    for label in ax[0].get_yticklabels():
        if label.get_text().endswith("(injected)"):
            label.set_color("C3")
            label.set_fontweight("bold")
    ax[0].set_title(f"{title}: possible fault modes (no bar: no fault)")
    for k in range(n):
        name = tr.test_names[k]
        unit = units.get(name)
        ax[1].plot(t, tr.r[:, k], lw=0.5, label=f"{name} [{unit}]" if unit else name)
        ax[2].plot(t, tr.T[:, k] / tr.J[k], lw=0.7, label=name)
        ax[3].step(t, tr.valid[:, k] * 0.8 + k, lw=0.6, where="post")
    ax[1].set_ylabel("residual r (unit per test)")
    ax[1].set_yscale("symlog")
    ax[2].axhline(1.0, color="k", lw=0.8, ls="--", label="threshold J")
    ax[2].set_ylabel("T / J [-]")
    ax[2].set_yscale("symlog", linthresh=0.1)
    ax[2].set_ylim(bottom=0.0)
    ax[3].set_yticks(range(n), tr.test_names)
    ax[3].set_ylabel("valid")
    ax[3].set_xlabel("time [s]")
    marks = run_marks(row, tr.dtcs) if row else {}
    for what, color, style in MARKS:
        if what in marks:
            for a in ax:
                a.axvline(marks[what], color=color, ls=style, lw=1.0,
                          label=f"{what} {marks[what]:.1f} s" if a is ax[0] else None)
    for a in ax:
        a.grid(True, lw=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_delay_cdfs(by_fault: dict[str, tuple[list[float], list[float], int]], path: Path,
                    title: str) -> None:
    """Empirical CDFs of detection and isolation delay per fault; a CDF ends below 1 by
    the share of runs that never got there, which its legend counts as "never". A fault
    no run got to is named in its panel with its count."""
    fig, ax = plt.subplots(1, 2, figsize=(13, 4.5), sharey=True)
    color = {fault: f"C{i % 10}" for i, fault in enumerate(by_fault)}    # one per fault
    for a, k, what in ((ax[0], 0, "detection"), (ax[1], 1, "isolation")):
        never = []
        for fault, runs in by_fault.items():
            d, n = runs[k], runs[2]
            if d:
                missed = f", never: {n - len(d)}" if len(d) < n else ""
                a.step([0.0, *d], [0.0, *(np.arange(1, len(d) + 1) / n)], where="post",
                       color=color[fault], label=f"{fault} ({len(d)}/{n}{missed})")
            else:
                never.append(f"{fault}: never ({n} of {n} runs)")
        if never:
            a.text(0.02, 0.97, f"no {what}:\n" + "\n".join(never), transform=a.transAxes,
                   va="top", fontsize=8, bbox={"facecolor": "white", "edgecolor": "0.6"})
        a.set_xscale("symlog", linthresh=1.0)
        a.set_xlabel(f"{what} delay after the fault [s]")
        a.set_ylim(0.0, 1.05)
        a.grid(True, lw=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="upper left", bbox_to_anchor=(0.0, -0.18), fontsize=8, ncol=2)
    ax[0].set_ylabel("share of runs")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_detectability(curves: dict, path: Path) -> None:
    """Share of runs isolated over fault size, one panel per system."""
    systems = sorted({s for _, s, _ in curves})
    fig, ax = plt.subplots(1, len(systems), figsize=(5 * len(systems), 4), squeeze=False)
    for (study, system, fault), pts in curves.items():
        a = ax[0][systems.index(system)]
        size = [p[0] for p in pts]
        a.plot(size, [p[2] for p in pts], marker="o", label=f"{fault}")
        a.set_title(f"System {system}")
    for a in ax[0]:
        a.axhline(0.9, color="k", lw=0.8, ls="--")
        a.set_xlabel("fault size (|1 - factor| or |offset| [V, rad/s])")
        a.set_ylabel("share isolated")
        a.set_xscale("log")
        a.grid(True, lw=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
