"""The study's figures (matplotlib, Agg): the Pareto front and the parameters' importance.

- ``pareto.png``: every completed trial on the first two objectives (one
  objective: against the trial number), the infeasible ones crossed, the
  feasible Pareto front joined, the chosen trial starred and trial 0 (the
  gains in force, when the spec starts from them) ringed;
- ``importance.png``: per objective, the importance of each parameter by
  Optuna's PED-ANOVA evaluator (``optuna.importance.PedAnovaImportanceEvaluator``:
  no extra dependency), over the completed trials.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

__all__ = ["write_plots", "importances"]


def importances(study, tspec) -> dict[str, dict[str, float]]:
    """``{objective: {param: importance}}`` (empty for an objective it cannot be had for, e.g. too few trials)."""
    import optuna
    from optuna.importance import PedAnovaImportanceEvaluator, get_param_importances

    out: dict[str, dict[str, float]] = {}
    done = [t for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
            if t.values is not None and all(math.isfinite(v) for v in t.values)]
    for i, o in enumerate(tspec.objectives):
        if len(done) < 3 or len(tspec.params) < 2:
            out[o.name] = {}
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                imp = get_param_importances(study, evaluator=PedAnovaImportanceEvaluator(),
                                            target=lambda t, i=i: t.values[i] if t.values is not None else math.nan,
                                            normalize=True)
            out[o.name] = {k: float(v) for k, v in imp.items()}
        except (ValueError, RuntimeError, ZeroDivisionError):
            out[o.name] = {}
    return out


def write_plots(study, tspec, out: Path, records: list[dict], chosen: dict | None) -> list[str]:
    """Write the figures into ``out``; returns their file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    obj = tspec.objectives
    done = [r for r in records if r["state"] == "COMPLETE"]
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    if len(obj) >= 2:
        a, b = obj[0].name, obj[1].name
        xy = lambda rs: (np.array([r[a] for r in rs], dtype=float), np.array([r[b] for r in rs], dtype=float))
        ax.set_xlabel(a)
        ax.set_ylabel(b)
    else:
        a = obj[0].name
        xy = lambda rs: (np.array([r["number"] for r in rs], dtype=float), np.array([r[a] for r in rs], dtype=float))
        ax.set_xlabel("trial")
        ax.set_ylabel(a)
    feas = [r for r in done if r["feasible"]]
    infeas = [r for r in done if not r["feasible"]]
    front = sorted([r for r in done if r["pareto"]], key=lambda r: xy([r])[0][0])
    if feas:
        ax.plot(*xy(feas), "o", color="C0", alpha=0.6, label=f"feasible ({len(feas)})")
    if infeas:
        ax.plot(*xy(infeas), "x", color="C3", alpha=0.7, label=f"infeasible: a constraint not met ({len(infeas)})")
    if front and len(obj) >= 2:
        ax.plot(*xy(front), "-", color="C1", lw=1.5, label=f"Pareto front ({len(front)})")
        ax.plot(*xy(front), "o", color="C1")
    ref = [r for r in done if r["number"] == 0] if tspec.start_from_defaults else []
    if ref:
        ax.plot(*xy(ref), "o", ms=14, mfc="none", mec="k", label="trial 0: the gains in force")
    if chosen is not None:
        c = [r for r in records if r["number"] == chosen["number"]]
        ax.plot(*xy(c), "*", ms=16, color="gold", mec="k", label=f"chosen: trial {chosen['number']}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"vtol-sitl tune {tspec.name}: {len(done)} completed of {len(records)} trials", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "pareto.png", dpi=110)
    plt.close(fig)
    names.append("pareto.png")

    imp = importances(study, tspec)
    if any(imp.values()):
        keys = [p.key for p in tspec.params]
        fig, ax = plt.subplots(figsize=(7.5, 0.45 * len(keys) + 1.8))
        h = 0.8 / max(1, len(imp))
        for j, (name, vals) in enumerate(imp.items()):
            ax.barh(np.arange(len(keys)) + j * h, [vals.get(k, 0.0) for k in keys], height=h, label=name)
        ax.set_yticks(np.arange(len(keys)) + 0.4 - h / 2)
        ax.set_yticklabels(keys, fontsize=8)
        ax.invert_yaxis()
        ax.set_xlabel("importance (PED-ANOVA, normalised per objective)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis="x")
        fig.tight_layout()
        fig.savefig(out / "importance.png", dpi=110)
        plt.close(fig)
        names.append("importance.png")
    return names
