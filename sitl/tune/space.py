"""The parameters a tune spec may search: any declared gain of a controller, bounds and scale from its declaration.

A controller's gains are a frozen dataclass whose fields carry their bounds,
unit and scale (:func:`controller.params.param`); :func:`declared` reads them.
A spec names a field (``[tune.params.CONTROLLER] FIELD = {}``) and may narrow
its bounds (``low``, ``high`` inside the declared ``[lo, hi]``, never outside)
or choose its scale (``log``, which needs ``low > 0``). :meth:`Param.distribution`
is the Optuna distribution the sampler draws from.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Param", "declared", "param_from_entry"]


@dataclass(frozen=True)
class Param:
    """One searched parameter: ``controller``'s gains field ``field`` over ``[low, high]``."""

    controller: str  # a controller of the campaign
    field: str  # a field of its gains dataclass
    name: str  # the ground-station name (controller.params.ParamSpec.name)
    low: float
    high: float
    log: bool
    integer: bool
    unit: str
    default: float  # the value in force without tuning (the scenario's)

    @property
    def key(self) -> str:
        """The Optuna parameter name: ``CONTROLLER.FIELD``."""
        return f"{self.controller}.{self.field}"

    def distribution(self):
        from optuna.distributions import FloatDistribution, IntDistribution

        if self.integer:
            return IntDistribution(int(self.low), int(self.high), log=self.log)
        return FloatDistribution(self.low, self.high, log=self.log)


def declared(gains_type) -> dict:
    """``{field: controller.params.ParamSpec}`` of a gains dataclass (the fields declared with ``gain``)."""
    from controller.params import param_table

    return {p.field: p for p in param_table(gains_type)}


def param_from_entry(controller: str, field: str, entry, specs: dict, default: float) -> Param:
    """A :class:`Param` from a spec entry ``{low, high, log}`` (each optional); ``ValueError`` names what is wrong."""
    import math

    if field not in specs:
        raise ValueError(f"not a declared parameter of {controller} ({', '.join(specs)})")
    p = specs[field]
    if not isinstance(entry, dict):
        raise ValueError("a table { low, high, log } (each optional; {} searches the declared bounds)")
    extra = sorted(set(entry) - {"low", "high", "log"})
    if extra:
        raise ValueError(f"unknown key {extra[0]!r} (low, high, log)")
    vals = {}
    for k in ("low", "high"):
        v = entry.get(k, p.lo if k == "low" else p.hi)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{k}: expected a finite number, got {v!r}")
        vals[k] = float(v)
    log = entry.get("log", p.log)
    if not isinstance(log, bool):
        raise ValueError(f"log: true or false, got {log!r}")
    lo, hi = vals["low"], vals["high"]
    unit = f" {p.unit}" if p.unit else ""
    if lo < p.lo or hi > p.hi:
        raise ValueError(f"[{lo:g}, {hi:g}] is outside its declared bounds [{p.lo:g}, {p.hi:g}]{unit} "
                         "(a spec may narrow them, not widen them)")
    if not lo < hi:
        raise ValueError(f"low must be below high, got [{lo:g}, {hi:g}]")
    if log and not lo > 0:
        raise ValueError(f"a log scale needs low > 0, got {lo:g}")
    return Param(controller, field, p.name, lo, hi, log, p.integer, p.unit, float(default))
