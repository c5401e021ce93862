"""The study's figures (matplotlib, Agg): the Pareto front and the parameters' importance.

- ``pareto.png``: every completed trial on the first two objectives (one
  objective: against the trial number; log axes), the infeasible ones
  crossed, the pruned ones (their values over the cases they flew) as small
  dots, the feasible Pareto front joined, the front of every completed trial
  (constraints ignored) dashed, a bound on an objective (a constraint on the
  same statistic) as a line, the chosen trial starred and trial 0 (the gains
  in force, when the spec starts from them) ringed; beside it, one panel per
  constraint on another statistic: the first objective against the
  constraint's value and its bound (which trials a constraint rules out);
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
    others = [k for k in tspec.constraints if k.name not in {o.name for o in obj[:2]}]
    fig, axs = plt.subplots(1, 1 + len(others), figsize=(7.5 + 4.5 * len(others), 5.5), squeeze=False)
    ax = axs[0][0]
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
    pruned = [r for r in records if r["state"] == "PRUNED"]
    if pruned:
        ax.plot(*xy(pruned), ".", color="0.6", label=f"pruned: over its first cases ({len(pruned)})")
    if len(obj) >= 2 and done:
        from sitl.tune.outputs import pareto_mask

        every = [dict(r, feasible=True) for r in done]
        loose = sorted([r for r, m in zip(every, pareto_mask(every, tspec)) if m], key=lambda r: xy([r])[0][0])
        ax.plot(*xy(loose), "--", color="0.4", lw=1.0, label="front of every completed trial (constraints ignored)")
        ref0 = next((r for r in records if r["number"] == 0), None)
        for k in tspec.constraints:  # a bound on the plotted objective
            if k.name == b:
                bound = k.max if k.max is not None else (
                    k.max_vs_defaults * ref0[f"constraint_{k.name}"] if ref0 is not None and k.max_vs_defaults else None)
                if bound is not None and math.isfinite(bound):
                    ax.axhline(bound, color="C2", lw=1.0, ls=":", label=f"bound: {b} <= {bound:.3g}")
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
    vals = np.concatenate([np.concatenate(xy(done)) if done else np.array([])])
    if done and np.all(vals[np.isfinite(vals)] > 0):
        ax.set_yscale("log")
        if len(obj) >= 2:
            ax.set_xscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title(f"vtol-sitl tune {tspec.name}: {len(done)} completed of {len(records)} trials", fontsize=10)
    ref0 = next((r for r in records if r["number"] == 0), None)
    for axc, k in zip(axs[0][1:], others):
        col = f"constraint_{k.name}"
        for rs, style, what in ((feas, "o", "feasible"), (infeas, "x", "infeasible")):
            if rs:
                axc.plot([r[obj[0].name] for r in rs], [r[col] for r in rs], style,
                         color="C0" if what == "feasible" else "C3", alpha=0.7, label=what)
        if ref0 is not None and ref0["state"] == "COMPLETE":
            axc.plot([ref0[obj[0].name]], [ref0[col]], "o", ms=14, mfc="none", mec="k", label="trial 0")
        for bound, text in ((k.max, "max"), (k.min, "min"), (
                k.max_vs_defaults * ref0[col] if k.max_vs_defaults and ref0 is not None else None, "bound")):
            if bound is not None and math.isfinite(bound):
                axc.axhline(bound, color="C2", ls=":", lw=1.0, label=f"{text} {bound:.3g}")
        axc.set_xlabel(obj[0].name)
        axc.set_ylabel(k.name)
        axc.set_xscale("log")
        axc.grid(alpha=0.3, which="both")
        axc.legend(fontsize=7)
        axc.set_title(f"constraint {k.name}", fontsize=10)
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
