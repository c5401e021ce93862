"""What a campaign's table says: per-controller summary, sensitivity ranking, Markdown.

The error of a flight is ``rms_w`` (RMS of ``|position error|`` after the
transient, :mod:`sitl.campaign.metrics`); a diverged flight counts as an
infinite error (it is the worst, and it sorts last in the rankings).

- :func:`summarize`: per controller, flights, pass rate, median / p95 / worst
  error, median max error after the transient, median settled time, diverged
  count, and the failure reasons counted;
- :func:`sensitivity`: per controller and sampled input, Spearman's rank
  correlation of the input with the error (``scipy.stats.spearmanr``), and the
  inputs ranked by the mean ``|rho|`` over the controllers;
- :func:`per_axis`: per controller, p50 and p95 over the flights of the error
  per axis after the transient (``rms_w_x/y/z``) and the median actuator
  rates (``thrust_rate_rms_w``, ``torque_rate_rms_w``), and, paired case by
  case against the first controller, how often it does better on each axis;
- :func:`summary_markdown`: all of it as ``summary.md``.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

__all__ = ["errors", "summarize", "sensitivity", "ranking", "summary_markdown", "text_table", "per_axis", "axis_table"]

AXES = ("rms_w_x", "rms_w_y", "rms_w_z")
RATES = ("thrust_rate_rms_w", "torque_rate_rms_w")


def errors(cols: dict, controller: str) -> np.ndarray:
    """``rms_w`` of the flights of ``controller``, in table order; NaN (diverged) as +inf."""
    sel = cols["controller"] == controller
    e = np.asarray(cols["rms_w"][sel], dtype=float)
    return np.where(np.isfinite(e), e, np.inf)


def _pct(e: np.ndarray, q: float) -> float:
    return float(np.percentile(e, q, method="linear")) if e.size else math.nan


def summarize(cols: dict, controllers) -> list[dict]:
    """One dict per controller (keys in the docstring)."""
    out = []
    for c in controllers:
        sel = cols["controller"] == c
        n = int(np.sum(sel))
        e = errors(cols, c)
        passed = np.asarray(cols["passed"][sel], dtype=bool)
        reasons = Counter()
        for r in cols["reason"][sel]:
            for part in str(r).split("; "):
                if part:
                    reasons["max error" if part.startswith("max error") else part.split(" ")[0].rstrip(":")] += 1
        mx = np.asarray(cols["max_err_w"][sel], dtype=float)
        st = np.asarray(cols["settle_time"][sel], dtype=float)
        out.append({
            "controller": c, "flights": n, "pass_rate": float(np.mean(passed)) if n else math.nan,
            "median": _pct(e, 50), "p95": _pct(e, 95), "worst": float(np.max(e)) if n else math.nan,
            "median_max_err_w": float(np.nanmedian(mx)) if np.any(np.isfinite(mx)) else math.nan,
            "median_settle": float(np.nanmedian(st)) if np.any(np.isfinite(st)) else math.nan,
            "unsettled": int(np.sum(~np.isfinite(st))), "diverged": int(np.sum(~np.isfinite(e))),
            "reasons": dict(reasons),
        })
    return out


def _col(cols: dict, name: str, sel) -> np.ndarray:
    e = np.asarray(cols[name][sel], dtype=float)
    return np.where(np.isnan(e), np.inf, e)


def _pct_inf(e: np.ndarray, q: float) -> float:
    """:func:`_pct` where a diverged (infinite) flight weighs in as infinite, not as NaN."""
    big = 1e300
    v = _pct(np.where(np.isfinite(e), e, big), q)
    return math.inf if v >= big * 1e-3 else v


def per_axis(cols: dict, controllers) -> list[dict]:
    """Per controller: ``{axis: (p50, p95)}`` for :data:`AXES`, the median of :data:`RATES`, and ``wins``
    ``{axis: fraction of the cases where it beats the first controller}`` (same case key, paired)."""
    if not all(k in cols for k in AXES + ("case_key",)):
        return []
    ref = controllers[0]
    rsel = cols["controller"] == ref
    ref_of = {k: i for i, k in zip(np.flatnonzero(rsel), cols["case_key"][rsel])}
    out = []
    for c in controllers:
        sel = cols["controller"] == c
        row = {"controller": c}
        for a in AXES:
            e = _col(cols, a, sel)
            row[a] = (_pct_inf(e, 50), _pct_inf(e, 95))
            idx = [(i, ref_of[k]) for i, k in zip(np.flatnonzero(sel), cols["case_key"][sel]) if k in ref_of]
            mine = np.array([cols[a][i] for i, _ in idx], dtype=float)
            theirs = np.array([cols[a][j] for _, j in idx], dtype=float)
            row[f"wins_{a}"] = float(np.mean(np.nan_to_num(mine, nan=np.inf) < np.nan_to_num(theirs, nan=np.inf))) \
                if idx and c != ref else math.nan
        for r in RATES:
            v = np.asarray(cols[r][sel], dtype=float) if r in cols else np.array([])
            row[r] = float(np.nanmedian(v)) if np.any(np.isfinite(v)) else math.nan
        out.append(row)
    return out


def axis_table(rows: list[dict], labels: dict | None = None) -> list[str]:
    """:func:`per_axis` as Markdown table lines."""
    labels = labels or {}
    if not rows:
        return []
    ref = labels.get(rows[0]["controller"], rows[0]["controller"])
    lines = ["| controller | x p50 | x p95 | y p50 | y p95 | z p50 | z p95 | thrust rate p50 (N/s) "
             f"| torque rate p50 (N m/s) | better than {ref} on x / y / z (paired) |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        axes = " | ".join(f"{_f(r[a][0])} | {_f(r[a][1])}" for a in AXES)
        wins = " / ".join("-" if math.isnan(r[f"wins_{a}"]) else f"{100 * r[f'wins_{a}']:.0f}%" for a in AXES)
        lines.append(f"| {labels.get(r['controller'], r['controller'])} | {axes} | {_f(r[RATES[0]], 3)} | "
                     f"{_f(r[RATES[1]], 3)} | {wins} |")
    return lines


def sensitivity(cols: dict, controllers, inputs) -> dict[str, dict[str, float]]:
    """``{controller: {input: Spearman rho of the input with the error}}`` (NaN when undefined)."""
    from scipy.stats import spearmanr

    out: dict[str, dict[str, float]] = {}
    for c in controllers:
        sel = cols["controller"] == c
        e = errors(cols, c)
        out[c] = {}
        for k in inputs:
            x = np.asarray(cols[k][sel], dtype=float)
            if x.size < 3 or np.all(x == x[0]) or np.all(e == e[0]):
                out[c][k] = math.nan
                continue
            fin = e[np.isfinite(e)]
            big = (float(fin.max()) if fin.size else 0.0) * 10 + 1  # diverged: above every finite error
            out[c][k] = float(spearmanr(x, np.where(np.isfinite(e), e, big)).statistic)
    return out


def ranking(sens: dict[str, dict[str, float]]) -> list[tuple[str, float]]:
    """Inputs by mean ``|rho|`` over the controllers, most influential first."""
    inputs = list(next(iter(sens.values()), {}))
    score = {k: float(np.nanmean([abs(s[k]) for s in sens.values()])) if any(
        math.isfinite(s[k]) for s in sens.values()) else 0.0 for k in inputs}
    return sorted(score.items(), key=lambda kv: -kv[1])


def _f(v: float, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if math.isinf(v):
        return "diverged"
    return f"{v:.{digits}f}"


def text_table(summary: list[dict], labels: dict | None = None) -> str:
    """The summary as aligned text (what the command prints)."""
    labels = labels or {}
    head = f"{'controller':28s} {'flights':>7s} {'pass':>6s} {'median':>8s} {'p95':>8s} {'worst':>9s} {'diverged':>8s}"
    lines = [head]
    for s in summary:
        lines.append(f"{labels.get(s['controller'], s['controller']):28s} {s['flights']:7d} "
                     f"{100 * s['pass_rate']:5.1f}% {_f(s['median']):>8s} {_f(s['p95']):>8s} {_f(s['worst']):>9s} "
                     f"{s['diverged']:8d}")
    return "\n".join(lines)


def summary_markdown(spec, summary: list[dict], sens: dict, labels: dict, stats: dict, plots: list[str],
                     axes: list[dict] | None = None) -> str:
    """``summary.md``: what was run, the table per controller, the ranking, the plots."""
    w = spec.rms_window_start
    lines = [
        f"# Campaign {spec.name}",
        "",
        spec.description or "",
        "",
        f"Scenario `{spec.scenario_source}`, {stats['cases']} cases x {len(summary)} controllers "
        f"({spec.design} design, seed {spec.seed}), {spec.duration:g} s flights. "
        f"Error: RMS of |position error| over t >= {w:g} s (`rms_w`, m); a diverged flight counts as infinite.",
        "",
        "Pass: " + (", ".join(filter(None, [
            f"rms_w <= {spec.criteria.rms_max:g} m" if spec.criteria.rms_max is not None else "",
            f"max |error| (t >= {w:g} s) <= {spec.criteria.max_error_max:g} m"
            if spec.criteria.max_error_max is not None else "",
            f"tilt <= {spec.criteria.tilt_max_deg:g} deg" if spec.criteria.tilt_max_deg is not None else "",
            f"no ground strike (down >= {spec.criteria.ground_ned:g} m)" if spec.criteria.ground_ned is not None else "",
        ])) or "finite state only") + "; always: the state stays finite.",
        f"Settled time: first t after which |error| <= {spec.criteria.settle_tol:g} m to the end of the flight.",
        "",
        "| controller | flights | pass rate | median rms_w (m) | p95 (m) | worst (m) | median max error t>=w (m) "
        "| median settled (s) | unsettled | diverged | failures |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for s in summary:
        why = ", ".join(f"{k} {v}" for k, v in sorted(s["reasons"].items())) or "-"
        lines.append(
            f"| {labels.get(s['controller'], s['controller'])} | {s['flights']} | {100 * s['pass_rate']:.1f}% | "
            f"{_f(s['median'])} | {_f(s['p95'])} | {_f(s['worst'])} | {_f(s['median_max_err_w'])} | "
            f"{_f(s['median_settle'], 2)} | {s['unsettled']} | {s['diverged']} | {why} |")
    if axes:
        lines += ["", f"## Per axis: RMS error over t >= {w:g} s (m), the actuators' rates", ""] + axis_table(axes, labels)
    rank = ranking(sens) if sens else []
    if rank:
        ctrls = list(sens)
        lines += ["", "## Sensitivity: Spearman rank correlation of each input with rms_w", "",
                  "| input | mean abs rho | " + " | ".join(labels.get(c, c) for c in ctrls) + " |",
                  "| --- | ---: | " + " | ".join("---:" for _ in ctrls) + " |"]
        for k, score in rank:
            lines.append(f"| `{k}` | {score:.3f} | " + " | ".join(_f(sens[c][k], 3) for c in ctrls) + " |")
    if plots:
        lines += ["", "## Plots", ""] + [f"![{p}]({p})" for p in plots]
    lines += ["", f"Flights this run: {stats['flown']} flown, {stats['skipped']} already in the table "
                  f"({stats['elapsed']:.1f} s wall).", ""]
    return "\n".join(lines)
