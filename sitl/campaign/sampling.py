"""Distributions of the inputs and the designs that sample them.

Every sampled input maps a unit coordinate ``u`` in ``[0, 1)`` to a value by
its inverse CDF (:meth:`Distribution.ppf`); a design draws the unit
coordinates of all cases at once, one column per sampled (not fixed) input in
the spec's order:

- ``random``: independent uniforms from ``numpy.random.default_rng(seed)``;
- ``lhs``: a Latin hypercube (``scipy.stats.qmc.LatinHypercube``), one stratum
  per case on every axis;
- ``sobol``: a scrambled Sobol sequence (``scipy.stats.qmc.Sobol``).

The whole design is drawn for the spec's number of cases, so the first ``N``
cases are the same whether ``N`` or all of them are flown (a Latin hypercube's
strata depend on the number of cases). Same seed, same table.
"""

from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

__all__ = ["Distribution", "DISTRIBUTIONS", "DESIGNS", "parse_distribution", "unit_design", "sample"]

DISTRIBUTIONS = ("fixed", "uniform", "normal", "loguniform", "choice")
DESIGNS = ("random", "lhs", "sobol")
_PARAMS = {
    "fixed": ({"value"}, set()),
    "uniform": ({"low", "high"}, set()),
    "normal": ({"mean", "std"}, {"low", "high"}),
    "loguniform": ({"low", "high"}, set()),
    "choice": ({"values"}, set()),
}


@dataclass(frozen=True)
class Distribution:
    """One input's distribution: ``kind`` of :data:`DISTRIBUTIONS` and its parameters."""

    kind: str
    params: Mapping[str, Any]

    @property
    def fixed(self) -> bool:
        return self.kind == "fixed"

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Values for unit coordinates ``u`` (inverse CDF)."""
        p = self.params
        u = np.asarray(u, dtype=float)
        if self.kind == "fixed":
            return np.full(u.shape, float(p["value"]))
        if self.kind == "uniform":
            return p["low"] + u * (p["high"] - p["low"])
        if self.kind == "loguniform":
            lo, hi = math.log(p["low"]), math.log(p["high"])
            return np.exp(lo + u * (hi - lo))
        if self.kind == "choice":
            vals = np.asarray(p["values"], dtype=float)
            return vals[np.minimum((u * len(vals)).astype(int), len(vals) - 1)]
        from scipy.stats import norm  # normal, truncated to [low, high] when given

        a = norm.cdf((p.get("low", -math.inf) - p["mean"]) / p["std"])
        b = norm.cdf((p.get("high", math.inf) - p["mean"]) / p["std"])
        return p["mean"] + p["std"] * norm.ppf(a + u * (b - a))

    def bounds(self) -> tuple[float, float]:
        """The smallest and largest value it can give."""
        p = self.params
        if self.kind == "fixed":
            return float(p["value"]), float(p["value"])
        if self.kind == "choice":
            return float(min(p["values"])), float(max(p["values"]))
        if self.kind == "normal":
            return float(p.get("low", -math.inf)), float(p.get("high", math.inf))
        return float(p["low"]), float(p["high"])


def _number(key: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{key}: expected a finite number, got {v!r}")
    return float(v)


def parse_distribution(value) -> Distribution:
    """A :class:`Distribution` from a spec entry: a number (fixed) or a table ``{dist = KIND, ...}``.

    Raises ``ValueError`` with a one-line reason (the caller names the field).
    """
    if not isinstance(value, dict):
        return Distribution("fixed", {"value": _number("value", value)})
    kind = value.get("dist")
    if kind not in DISTRIBUTIONS:
        if kind is None:
            raise ValueError(f"no 'dist' ({', '.join(DISTRIBUTIONS)})")
        raise ValueError(f"unknown distribution {kind!r} ({', '.join(DISTRIBUTIONS)})")
    need, optional = _PARAMS[kind]
    given = set(value) - {"dist"}
    if need - given:
        raise ValueError(f"{kind} needs {', '.join(sorted(need - given))}")
    if given - need - optional:
        raise ValueError(f"{kind}: unknown parameter {', '.join(sorted(given - need - optional))} "
                         f"({', '.join(sorted(need | optional))})")
    if kind == "choice":
        vals = value["values"]
        if not isinstance(vals, list) or not vals:
            raise ValueError("choice: values must be a non-empty list of numbers")
        params = {"values": tuple(_number("values", v) for v in vals)}
    else:
        params = {k: _number(k, value[k]) for k in given}
    if kind in ("uniform", "loguniform") and not params["low"] < params["high"]:
        raise ValueError(f"{kind}: low must be below high, got low={params['low']:g} high={params['high']:g}")
    if kind == "loguniform" and params["low"] <= 0:
        raise ValueError(f"loguniform: low must be positive, got {params['low']:g}")
    if kind == "normal":
        if params["std"] <= 0:
            raise ValueError(f"normal: std must be positive, got {params['std']:g}")
        if params.get("low", -math.inf) >= params.get("high", math.inf):
            raise ValueError("normal: low must be below high")
    return Distribution(kind, params)


def _rng_kw(cls, seed: int) -> dict:
    """The seeding keyword of a ``scipy.stats.qmc`` engine (``rng`` from scipy 1.15, ``seed`` before)."""
    name = "rng" if "rng" in inspect.signature(cls.__init__).parameters else "seed"
    return {name: np.random.default_rng(seed)}


def unit_design(design: str, n: int, d: int, seed: int) -> np.ndarray:
    """``(n, d)`` unit coordinates in ``[0, 1)`` of the design ``design``."""
    if d == 0:
        return np.zeros((n, 0))
    if design == "random":
        return np.random.default_rng(seed).random((n, d))
    from scipy.stats import qmc

    if design == "lhs":
        return qmc.LatinHypercube(d, **_rng_kw(qmc.LatinHypercube, seed)).random(n)
    if design == "sobol":
        with warnings.catch_warnings():  # n need not be a power of 2 for a prefix of the sequence
            warnings.simplefilter("ignore", UserWarning)
            return qmc.Sobol(d, scramble=True, **_rng_kw(qmc.Sobol, seed)).random(n)
    raise ValueError(f"unknown design {design!r} ({', '.join(DESIGNS)})")


def sample(inputs: Mapping[str, Distribution], design: str, n: int, seed: int) -> dict[str, np.ndarray]:
    """Values of every input for ``n`` cases: ``{name: (n,) array}``, in the order of ``inputs``."""
    sampled = [k for k, dist in inputs.items() if not dist.fixed]
    u = unit_design(design, n, len(sampled), seed)
    col = {k: j for j, k in enumerate(sampled)}
    return {k: (dist.ppf(np.zeros(n)) if dist.fixed else dist.ppf(u[:, col[k]])) for k, dist in inputs.items()}
