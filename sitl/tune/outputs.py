"""What a study leaves: the trials table, the feasible Pareto front, the chosen trial, its gains file.

- ``OUT/trials.parquet``: one row per trial: ``number``, ``state``, one column
  per parameter (``CONTROLLER.FIELD``), one per objective and constraint
  (their names, :mod:`sitl.tune.objectives`), ``feasible``, ``pareto`` (on
  the feasible Pareto front), ``cases_flown``, ``keys`` (the keys of its
  campaign rows in ``OUT/rows``, comma separated, case order);
- ``OUT/gains.toml``: the chosen trial's parameters as a gains file
  (:mod:`controller.gains_file`): of the feasible Pareto front, the trial best
  on the spec's ``select`` objective;
- ``OUT/tune.json``: the spec, the counts, the chosen trial and its values, and
  every run of the command on the folder (``runs``: command, wall time,
  trials told, flights flown), the latest last.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["trial_records", "pareto_mask", "choose", "write_outputs"]


def trial_records(study, tspec) -> list[dict]:
    """One dict per trial (the columns of ``trials.parquet``)."""
    out = []
    for t in study.get_trials(deepcopy=False):
        ua = t.user_attrs
        row = {"number": t.number, "state": t.state.name}
        for p in tspec.params:
            row[p.key] = float(t.params.get(p.key, math.nan))
        ov, cv = ua.get("objective_values", {}), ua.get("constraint_values", {})
        for o in tspec.objectives:
            row[o.name] = float(ov.get(o.name, math.nan))
        for k in tspec.constraints:
            row[f"constraint_{k.name}"] = float(cv.get(k.name, math.nan))
        viol = ua.get("constraints", [])
        row["feasible"] = bool(t.state.name == "COMPLETE" and all(v <= 0 for v in viol))
        row["cases_flown"] = int(ua.get("cases_flown", 0))
        row["keys"] = ",".join(ua.get("keys", []))
        out.append(row)
    marks = pareto_mask(out, tspec)
    for r, m in zip(out, marks):
        r["pareto"] = bool(m)
    return out


def pareto_mask(records: list[dict], tspec) -> np.ndarray:
    """Which records are on the Pareto front of the feasible completed trials (every objective minimised
    after its direction is applied)."""
    sign = np.array([1.0 if o.direction == "minimize" else -1.0 for o in tspec.objectives])
    vals = np.array([[r[o.name] for o in tspec.objectives] for r in records], dtype=float).reshape(-1, len(sign))
    ok = np.array([r["feasible"] and np.all(np.isfinite(v)) for r, v in zip(records, vals)], dtype=bool)
    v = vals * sign
    mask = np.zeros(len(records), dtype=bool)
    for i in np.flatnonzero(ok):
        others = v[ok]
        dominated = np.any(np.all(others <= v[i], axis=1) & np.any(others < v[i], axis=1))
        mask[i] = not dominated
    return mask


def choose(records: list[dict], tspec) -> dict | None:
    """The Pareto-front trial best on the ``select`` objective (None when no trial is feasible)."""
    front = [r for r in records if r["pareto"]]
    if not front:
        return None
    o = tspec.objectives[tspec.select]
    sign = 1.0 if o.direction == "minimize" else -1.0
    return min(front, key=lambda r: (sign * r[o.name], r["number"]))


def write_outputs(study, tspec, out: Path, *, wall_s: float | None = None, command: str = "",
                  told: int = 0, flown: int = 0) -> dict:
    """Write ``trials.parquet``, ``gains.toml`` (when a trial is feasible) and ``tune.json``; returns the
    summary (also ``tune.json``'s content)."""
    from controller.gains_file import gains_class, write_gains_file
    from controller.scenario import scenario_from_dict
    from sitl.campaign.results import rows_to_table
    from sitl.tune.driver import trial_gains

    import pyarrow.parquet as pq

    records = trial_records(study, tspec)
    if records:
        pq.write_table(rows_to_table(records), out / "trials.parquet")
    best = choose(records, tspec)
    counts = {}
    for r in records:
        counts[r["state"]] = counts.get(r["state"], 0) + 1
    summary = {"spec": tspec.source, "name": tspec.name, "study_digest": tspec.digest(), "trials": len(records),
               "states": counts, "feasible": sum(r["feasible"] for r in records),
               "pareto": [r["number"] for r in records if r["pareto"]],
               "objectives": [o.name for o in tspec.objectives], "select": tspec.objectives[tspec.select].name,
               "chosen": None}
    gains_path = out / "gains.toml"
    if best is not None:
        params = {p.key: best[p.key] for p in tspec.params}
        gains = trial_gains(params)
        sc = scenario_from_dict(tspec.campaign.scenario_doc, tspec.campaign.scenario_source)
        classes = {c: gains_class(sc.controller(c)) for c in gains}
        vals = ", ".join(f"{o.name} = {best[o.name]:.4g}" for o in tspec.objectives)
        header = (f"vtol-sitl tune {tspec.source}: trial {best['number']} of {len(records)} "
                  f"(best {tspec.objectives[tspec.select].name} on the feasible Pareto front)\n{vals}\n"
                  f"use: vtol-sitl fly MISSION --gains {gains_path.name}, vtol-sitl campaign SPEC --gains ...")
        write_gains_file(gains_path, gains, header, classes)
        summary["chosen"] = {"number": best["number"], "params": params,
                             "objectives": {o.name: best[o.name] for o in tspec.objectives},
                             "constraints": {k.name: best[f"constraint_{k.name}"] for k in tspec.constraints},
                             "gains_file": str(gains_path)}
    elif gains_path.exists():
        gains_path.unlink()  # a previous run's choice is not this study's
    runs = []
    try:
        runs = json.loads((out / "tune.json").read_text()).get("runs", [])
    except (OSError, ValueError):
        pass
    runs.append({"command": command, "wall_s": wall_s, "told": told, "flown": flown})
    summary["runs"] = runs
    (out / "tune.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return summary
