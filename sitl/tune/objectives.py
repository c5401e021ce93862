"""Objectives and constraints of a trial: statistics of one column of its campaign rows.

An objective is ``STAT`` of the column ``METRIC`` over the trial's flights
(``[[tune.objectives]] metric = "rms_w", stat = "p95"``), to minimise or
maximise; its name is ``STAT_METRIC`` (``p95_rms_w``). A constraint bounds one
(``[[tune.constraints]] metric = "torque_rate_rms_w", stat = "p50", max = 2.0``):
feasible when ``STAT <= max`` (and ``>= min``), given to the sampler as
``STAT - max`` (Optuna's convention: ``<= 0`` is feasible). ``max_vs_defaults = R``
bounds it by ``R`` times trial 0's value (the gains in force, when the study
starts from them): "no more actuator noise than the paper's gains pass".

Statistics: ``pNN`` (the NN-th percentile, linear; ``median`` is ``p50``),
``mean``, ``max``, ``min``, and ``count``, the number of flights where the
column is finite (``ground_strike_t`` is NaN unless the vehicle struck the
ground: ``count`` of it is the number of strikes). A flight that diverged has
NaN metrics: for every other statistic NaN counts as the worst value (``+inf``
for a minimised objective or an upper bound, ``-inf`` otherwise), as the
campaign's report counts a diverged flight as an infinite error.

The columns (:data:`COLUMNS`) are the campaign's metrics
(:data:`sitl.campaign.metrics.METRICS`) and ``passed``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from sitl.campaign.metrics import METRICS

__all__ = ["COLUMNS", "Objective", "Constraint", "check_stat", "statistic"]

COLUMNS = METRICS + ("passed",)
_PCT = re.compile(r"^p(\d{1,2}(\.\d+)?|100)$")
STATS = ("pNN", "median", "mean", "max", "min", "count")


def check_stat(stat: str) -> str:
    """The canonical name of ``stat`` (``median`` -> ``p50``); ``ValueError`` for an unknown one."""
    if stat == "median":
        return "p50"
    if stat in ("mean", "max", "min", "count") or _PCT.match(stat):
        return stat
    raise ValueError(f"unknown statistic {stat!r} ({', '.join(STATS)}, e.g. p50, p95)")


def statistic(values, stat: str, worst: float = math.inf) -> float:
    """``stat`` of ``values`` (a column over flights), NaN taken as ``worst`` (but for ``count``)."""
    v = np.asarray(values, dtype=float)
    if stat == "count":
        return float(np.sum(np.isfinite(v)))
    if v.size == 0:
        return math.nan
    v = np.where(np.isnan(v), worst, v)
    if stat == "mean":
        return float(np.mean(v))
    if stat == "max":
        return float(np.max(v))
    if stat == "min":
        return float(np.min(v))
    return float(np.percentile(v, float(stat[1:]), method="linear"))


@dataclass(frozen=True)
class Objective:
    metric: str  # a column of the rows (COLUMNS)
    stat: str  # canonical (check_stat)
    direction: str  # "minimize" or "maximize"

    @property
    def name(self) -> str:
        return f"{self.stat}_{self.metric}"

    def value(self, rows: list[dict]) -> float:
        worst = math.inf if self.direction == "minimize" else -math.inf
        return statistic([r[self.metric] for r in rows], self.stat, worst)


@dataclass(frozen=True)
class Constraint:
    metric: str
    stat: str
    max: float | None  # feasible when the statistic is <= max
    min: float | None  # and >= min
    max_vs_defaults: float | None = None  # and <= this times trial 0's value

    @property
    def name(self) -> str:
        return f"{self.stat}_{self.metric}"

    def value(self, rows: list[dict]) -> float:
        up = self.max is not None or self.max_vs_defaults is not None
        return statistic([r[self.metric] for r in rows], self.stat, math.inf if up else -math.inf)

    def violations(self, value: float, defaults: float = math.nan) -> dict[str, float]:
        """Optuna's constraint values of ``value`` (``<= 0``: met), one per bound, by name (``NAME.max``);
        ``defaults``: trial 0's value, for ``max_vs_defaults``."""
        out = {}
        if self.max is not None:
            out[f"{self.name}.max"] = value - self.max
        if self.min is not None:
            out[f"{self.name}.min"] = self.min - value
        if self.max_vs_defaults is not None:
            out[f"{self.name}.max_vs_defaults"] = value - self.max_vs_defaults * defaults
        return {k: min(max(c, -1e12), 1e12) if math.isfinite(c) else 1e12 for k, c in out.items()}
