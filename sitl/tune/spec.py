"""A tune spec: a campaign spec (the envelope every trial flies) plus a ``[tune]`` table, read and checked.

Everything outside ``[tune]`` is a campaign spec (``campaigns/README.md``):
the scenario, the cases and their inputs, the environment (sensors,
estimator, wind), the criteria. ``[tune]`` (field by field in
``docs/tuning.md``)::

    [tune]
    trials = 40                 # trials in all
    parallel = 4                # trials flown at once (a batch); part of the study, not of the machine
    sampler = "tpe"             # tpe, nsgaii, random
    seed = 0                    # the sampler's
    start_from_defaults = true  # trial 0: the gains in force (the paper's)
    select = "p95_rms_w"        # the objective that picks the best of the feasible Pareto front

    [tune.params.wang_su_repaired]     # CONTROLLER: FIELD = { low, high, log } (each optional)
    w0_z = { low = 5.0, high = 80.0 }

    [[tune.objectives]]                # one or more
    metric = "rms_w"
    stat = "p95"
    direction = "minimize"

    [[tune.constraints]]               # none or more
    metric = "torque_rate_rms_w"
    stat = "p50"
    max = 2.0

    [tune.prune]                       # Optuna's pruners on the first cases of a trial
    pruner = "median"                  # none, median, percentile, successive_halving
    objective = "p95_rms_w"            # which objective's partial value (default the first)

A problem raises :class:`sitl.campaign.spec.SpecError` naming the field, e.g.
``spec.toml: tune.params.wang_su_repaired.w0_z: [1, 500] is outside its declared bounds [0.5, 200] rad/s``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from sitl.campaign.spec import CampaignSpec, SpecError, canonical_hash, spec_from_dict
from sitl.tune.objectives import COLUMNS, Constraint, Objective, check_stat
from sitl.tune.space import Param, declared, param_from_entry

__all__ = ["TuneSpec", "Prune", "load_tune_spec", "tune_spec_from_dict", "SAMPLERS", "PRUNERS"]

SAMPLERS = ("tpe", "nsgaii", "random")
PRUNERS = ("none", "median", "percentile", "successive_halving")
_TUNE = {"trials", "parallel", "sampler", "seed", "start_from_defaults", "select", "params", "objectives",
         "constraints", "prune", "startup_trials", "population"}


@dataclass(frozen=True)
class Prune:
    pruner: str = "none"
    objective: int = 0  # index into the objectives
    startup_trials: int = 4  # completed trials before any pruning
    warmup_cases: int = 2  # cases flown before a trial may be pruned
    percentile: float = 50.0  # percentile pruner: pruned when worse than this percentile
    min_cases: int = 1  # successive halving: minimum resource (cases)
    reduction_factor: int = 3  # successive halving


@dataclass(frozen=True)
class TuneSpec:
    campaign: CampaignSpec  # the envelope; its controllers are the tuned ones
    params: tuple[Param, ...]
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    trials: int
    parallel: int
    sampler: str
    seed: int
    start_from_defaults: bool
    select: int  # index into the objectives
    prune: Prune
    startup_trials: int  # TPE's random start
    population: int  # NSGA-II's population size
    source: str

    @property
    def name(self) -> str:
        return self.campaign.name

    @property
    def controllers(self) -> tuple[str, ...]:
        """The tuned controllers (what every trial flies), in the campaign's order."""
        tuned = {p.controller for p in self.params}
        return tuple(c for c in self.campaign.controllers if c in tuned)

    def digest(self) -> str:
        """What makes two runs the same study (everything but the number of trials)."""
        c = self.campaign
        return canonical_hash({
            "scenario": c.scenario_doc, "controllers": self.controllers, "cases": c.cases, "seed": c.seed,
            "design": c.design, "duration": c.duration, "window": c.rms_window_start,
            "inputs": {k: [d.kind, d.params] for k, d in c.inputs.items()}, "criteria": repr(c.criteria),
            "environment": dict(c.environment),
            "params": [repr(p) for p in self.params], "objectives": [repr(o) for o in self.objectives],
            "constraints": [repr(k) for k in self.constraints], "parallel": self.parallel,
            "sampler": self.sampler, "tune_seed": self.seed, "defaults": self.start_from_defaults,
            "prune": repr(self.prune), "startup": self.startup_trials, "population": self.population,
        })[:16]

    def defaults(self) -> dict[str, float]:
        return {p.key: p.default for p in self.params}


def load_tune_spec(path: str | Path) -> TuneSpec:
    """Read and check a tune spec; raises :class:`SpecError` (one line naming the field)."""
    src = str(path)
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise SpecError(src, "", e.strerror or str(e)) from None
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(src, "", f"not TOML: {e}") from None
    return tune_spec_from_dict(d, src, p.resolve().parent)


def _int(t: Mapping, key: str, src: str, default: int, low: int) -> int:
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise SpecError(src, f"tune.{key}", f"an integer >= {low}, got {v!r}")
    return v


def _table_list(t: Mapping, key: str, src: str) -> list[dict]:
    v = t.get(key, [])
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise SpecError(src, f"tune.{key}", f"an array of tables ([[tune.{key}]]), got {v!r}")
    return v


def _objectives(t: Mapping, src: str) -> list[Objective]:
    raw = _table_list(t, "objectives", src)
    if not raw:
        raise SpecError(src, "tune.objectives", "at least one ([[tune.objectives]] metric = \"rms_w\", stat = \"p95\")")
    out = []
    for i, o in enumerate(raw):
        where = f"tune.objectives[{i}]"
        extra = sorted(set(o) - {"metric", "stat", "direction"})
        if extra:
            raise SpecError(src, f"{where}.{extra[0]}", "unknown field (metric, stat, direction)")
        metric, stat = o.get("metric"), o.get("stat", "mean")
        if metric not in COLUMNS:
            raise SpecError(src, f"{where}.metric", f"{metric!r} is not a column of the campaign's rows "
                                                    f"({', '.join(COLUMNS)})")
        try:
            stat = check_stat(stat if isinstance(stat, str) else repr(stat))
        except ValueError as e:
            raise SpecError(src, f"{where}.stat", str(e)) from None
        direction = o.get("direction", "minimize")
        if direction not in ("minimize", "maximize"):
            raise SpecError(src, f"{where}.direction", f"minimize or maximize, got {direction!r}")
        ob = Objective(metric, stat, direction)
        if any(x.name == ob.name for x in out):
            raise SpecError(src, where, f"{ob.name} is already an objective")
        out.append(ob)
    return out


def _constraints(t: Mapping, src: str) -> list[Constraint]:
    out = []
    for i, c in enumerate(_table_list(t, "constraints", src)):
        where = f"tune.constraints[{i}]"
        extra = sorted(set(c) - {"metric", "stat", "max", "min", "max_vs_defaults"})
        if extra:
            raise SpecError(src, f"{where}.{extra[0]}", "unknown field (metric, stat, max, min, max_vs_defaults)")
        metric = c.get("metric")
        if metric not in COLUMNS:
            raise SpecError(src, f"{where}.metric", f"{metric!r} is not a column of the campaign's rows "
                                                    f"({', '.join(COLUMNS)})")
        try:
            stat = check_stat(c.get("stat", "max") if isinstance(c.get("stat", "max"), str) else repr(c["stat"]))
        except ValueError as e:
            raise SpecError(src, f"{where}.stat", str(e)) from None
        bounds = {}
        for k in ("max", "min", "max_vs_defaults"):
            v = c.get(k)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
                raise SpecError(src, f"{where}.{k}", f"a finite number, got {v!r}")
            bounds[k] = None if v is None else float(v)
        if all(v is None for v in bounds.values()):
            raise SpecError(src, where, "needs max, min or max_vs_defaults")
        if bounds["max_vs_defaults"] is not None and not bounds["max_vs_defaults"] > 0:
            raise SpecError(src, f"{where}.max_vs_defaults", f"a positive ratio, got {bounds['max_vs_defaults']:g}")
        out.append(Constraint(metric, stat, bounds["max"], bounds["min"], bounds["max_vs_defaults"]))
    return out


def _params(t: Mapping, campaign: CampaignSpec, src: str) -> list[Param]:
    from controller.gains_file import gains_class
    from controller.scenario import make_controller, scenario_from_dict

    raw = t.get("params")
    if not isinstance(raw, dict) or not raw:
        raise SpecError(src, "tune.params", "a table per controller: [tune.params.CONTROLLER] FIELD = {}")
    scenario = scenario_from_dict(campaign.scenario_doc, campaign.scenario_source)
    out = []
    for ctrl, fields in raw.items():
        where = f"tune.params.{ctrl}"
        if ctrl not in campaign.controllers:
            raise SpecError(src, where, f"not a controller of this campaign ({', '.join(campaign.controllers)})")
        if not isinstance(fields, dict) or not fields:
            raise SpecError(src, where, "a table of FIELD = { low, high, log }")
        specs = declared(gains_class(scenario.controller(ctrl)))
        gains = make_controller(scenario, ctrl, 0).gains
        for f, entry in fields.items():
            try:
                out.append(param_from_entry(ctrl, f, entry, specs, getattr(gains, f, math.nan)))
            except ValueError as e:
                raise SpecError(src, f"{where}.{f}", str(e)) from None
    return out


def _prune(t: Mapping, objectives: list[Objective], src: str) -> Prune:
    raw = t.get("prune", {})
    if not isinstance(raw, dict):
        raise SpecError(src, "tune.prune", "a table")
    known = {"pruner", "objective", "startup_trials", "warmup_cases", "percentile", "min_cases", "reduction_factor"}
    extra = sorted(set(raw) - known)
    if extra:
        raise SpecError(src, f"tune.prune.{extra[0]}", f"unknown field ({', '.join(sorted(known))})")
    pruner = raw.get("pruner", "none")
    if pruner not in PRUNERS:
        raise SpecError(src, "tune.prune.pruner", f"unknown pruner {pruner!r} ({', '.join(PRUNERS)})")
    names = [o.name for o in objectives]
    obj = raw.get("objective", names[0])
    if obj not in names:
        raise SpecError(src, "tune.prune.objective", f"{obj!r} is not an objective ({', '.join(names)})")
    kw: dict[str, Any] = {}
    for k, low in (("startup_trials", 0), ("warmup_cases", 0), ("min_cases", 1), ("reduction_factor", 2)):
        if k in raw:
            v = raw[k]
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise SpecError(src, f"tune.prune.{k}", f"an integer >= {low}, got {v!r}")
            kw[k] = v
    if "percentile" in raw:
        v = raw["percentile"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 100:
            raise SpecError(src, "tune.prune.percentile", f"a number in (0, 100), got {v!r}")
        kw["percentile"] = float(v)
    return Prune(pruner=pruner, objective=names.index(obj), **kw)


def tune_spec_from_dict(d: Mapping, src: str = "<spec>", spec_dir: Path = Path(".")) -> TuneSpec:
    """:func:`load_tune_spec` on a parsed document."""
    t = d.get("tune")
    if not isinstance(t, dict):
        raise SpecError(src, "tune", "missing: a [tune] table (params, objectives; docs/tuning.md)")
    extra = sorted(set(t) - _TUNE)
    if extra:
        raise SpecError(src, f"tune.{extra[0]}", f"unknown field (known: {', '.join(sorted(_TUNE))})")
    campaign = spec_from_dict({k: v for k, v in d.items() if k != "tune"}, src, spec_dir)
    params = _params(t, campaign, src)
    objectives = _objectives(t, src)
    constraints = _constraints(t, src)
    sampler = t.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise SpecError(src, "tune.sampler", f"unknown sampler {sampler!r} ({', '.join(SAMPLERS)})")
    names = [o.name for o in objectives]
    select = t.get("select", names[0])
    if select not in names:
        raise SpecError(src, "tune.select", f"{select!r} is not an objective ({', '.join(names)})")
    defaults = t.get("start_from_defaults", True)
    if not isinstance(defaults, bool):
        raise SpecError(src, "tune.start_from_defaults", f"true or false, got {defaults!r}")
    for i, k in enumerate(constraints):
        if k.max_vs_defaults is not None and not defaults:
            raise SpecError(src, f"tune.constraints[{i}].max_vs_defaults", "needs start_from_defaults = true")
    return TuneSpec(
        campaign=campaign, params=tuple(params), objectives=tuple(objectives), constraints=tuple(constraints),
        trials=_int(t, "trials", src, 20, 1), parallel=_int(t, "parallel", src, 2, 1), sampler=sampler,
        seed=_int(t, "seed", src, 0, 0), start_from_defaults=defaults, select=names.index(select),
        prune=_prune(t, objectives, src), startup_trials=_int(t, "startup_trials", src, 10, 0),
        population=_int(t, "population", src, 8, 2), source=src,
    )
