"""The campaign's figures (matplotlib, Agg), written next to ``summary.md``.

- ``rms_by_controller.png``: the distribution of the error ``rms_w`` per
  controller (box plot, log scale; diverged flights counted in the label);
- ``pass_fail.png``: pass/fail of each flight over the two most influential
  inputs (:func:`sitl.campaign.report.ranking`), one panel per controller;
- ``sensitivity.png``: Spearman's rho of every sampled input with the error,
  per controller, inputs in ranking order.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sitl.campaign.report import errors, ranking

__all__ = ["write_campaign_plots"]


def write_campaign_plots(out: Path, cols: dict, controllers, sens: dict, labels: dict) -> list[str]:
    """Write the figures into ``out``; returns their file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []

    def save(fig, fname):
        fig.tight_layout()
        fig.savefig(out / fname, dpi=100)
        plt.close(fig)
        names.append(fname)

    # 1. error distribution per controller
    fig, ax = plt.subplots(figsize=(max(6.0, 1.8 * len(controllers)), 4.5))
    data, ticks = [], []
    for c in controllers:
        e = errors(cols, c)
        fin = e[np.isfinite(e)]
        data.append(fin if fin.size else np.array([np.nan]))
        div = e.size - fin.size
        ticks.append(labels.get(c, c) + (f"\n({div} diverged)" if div else ""))
    ax.boxplot(data, whis=(5, 95), showfliers=True)
    ax.set_xticks(range(1, len(ticks) + 1), ticks, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("rms_w: RMS |position error| after the transient, m")
    ax.set_title("Tracking error per controller (box: quartiles, whiskers: 5-95 %)")
    ax.grid(alpha=0.3, which="both", axis="y")
    save(fig, "rms_by_controller.png")

    rank = ranking(sens)
    # 2. pass/fail over the two most influential inputs
    top = [k for k, _ in rank[:2]]
    if len(top) == 2:
        n = len(controllers)
        fig, axs = plt.subplots(1, n, figsize=(3.6 * n, 3.6), squeeze=False, sharex=True, sharey=True)
        for ax, c in zip(axs[0], controllers):
            sel = cols["controller"] == c
            x, y = np.asarray(cols[top[0]][sel], float), np.asarray(cols[top[1]][sel], float)
            ok = np.asarray(cols["passed"][sel], bool)
            ax.scatter(x[ok], y[ok], s=12, c="C2", marker="o", label=f"pass ({ok.sum()})")
            ax.scatter(x[~ok], y[~ok], s=16, c="C3", marker="x", label=f"fail ({(~ok).sum()})")
            ax.set_title(labels.get(c, c), fontsize=9)
            ax.set_xlabel(top[0])
            ax.legend(fontsize=7, loc="best")
            ax.grid(alpha=0.3)
        axs[0, 0].set_ylabel(top[1])
        fig.suptitle("Pass / fail over the two most influential inputs", fontsize=10)
        save(fig, "pass_fail.png")

    # 3. sensitivity ranking
    if rank:
        keys = [k for k, _ in rank]
        fig, ax = plt.subplots(figsize=(7.0, 0.12 * len(keys) * max(1, len(controllers)) + 1.5))
        h = 0.8 / max(1, len(controllers))
        for j, c in enumerate(controllers):
            rho = [sens[c][k] if math.isfinite(sens[c][k]) else 0.0 for k in keys]
            ax.barh(np.arange(len(keys)) + j * h - 0.4 + h / 2, rho, height=h, label=labels.get(c, c))
        ax.set_yticks(range(len(keys)), keys, fontsize=8)
        ax.invert_yaxis()
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlim(-1, 1)
        ax.set_xlabel("Spearman rho of the input with rms_w")
        ax.set_title("Sensitivity ranking (most influential on top)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, axis="x")
        save(fig, "sensitivity.png")
    return names
