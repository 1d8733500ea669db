"""Figures of one run like the spec's Figures 4.7-4.9 and 4.29: possible fault modes
over time, residuals, normalised test quantities with the threshold, valid flags."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_trace(tr, path: Path, title: str) -> None:
    t = tr.tick * tr.dt
    n = len(tr.test_names)
    fig, ax = plt.subplots(4, 1, sharex=True, figsize=(11, 11),
                           gridspec_kw={"height_ratios": [2, 3, 3, 1.5]})
    for i, f in enumerate(tr.faults):
        on = (tr.candidates >> i) & 1
        ax[0].fill_between(t, i - 0.4 * on, i + 0.4 * on, step="post", lw=0)
    ax[0].set_yticks(range(len(tr.faults)), tr.faults)
    ax[0].set_title(f"{title}: possible fault modes (no bar: no fault)")
    for k in range(n):
        ax[1].plot(t, tr.r[:, k], lw=0.5, label=tr.test_names[k])
        ax[2].plot(t, tr.T[:, k] / tr.J[k], lw=0.7, label=tr.test_names[k])
        ax[3].step(t, tr.valid[:, k] * 0.8 + k, lw=0.6, where="post")
    ax[1].set_ylabel("residual r")
    ax[1].set_yscale("symlog")
    ax[1].legend(loc="upper right", ncol=n)
    ax[2].axhline(1.0, color="k", lw=0.8, ls="--")
    ax[2].set_ylabel("T / J")
    ax[2].set_yscale("symlog", linthresh=0.1)
    ax[2].set_ylim(bottom=0.0)
    ax[3].set_yticks(range(n), tr.test_names)
    ax[3].set_ylabel("valid")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_delay_cdfs(by_fault: dict[str, tuple[list[float], list[float], int]], path: Path,
                    title: str) -> None:
    """Empirical CDFs of detection and isolation delay per fault; a CDF ends below 1 by
    the share of runs that never got there."""
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for fault, (det, iso, n) in by_fault.items():
        for a, d in zip(ax, (det, iso)):
            if d:
                a.step([0.0, *d], [0.0, *(np.arange(1, len(d) + 1) / n)], where="post",
                       label=f"{fault} ({len(d)}/{n})")
    for a, what in zip(ax, ("detection", "isolation")):
        a.set_xscale("symlog", linthresh=1.0)
        a.set_xlabel(f"{what} delay after the fault [s]")
        a.grid(True, lw=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="lower right", fontsize=8)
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
