"""Figures of one run like the spec's Figures 4.7-4.9 and 4.29: possible fault modes
over time, residuals, normalised test quantities with the threshold, valid flags."""

from __future__ import annotations

from pathlib import Path

import matplotlib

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
