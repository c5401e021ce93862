"""A campaign spec (TOML, documented field by field in ``campaigns/README.md``), read and checked.

:func:`load_spec` reads and validates everything before anything runs: the
fields and their types, the scenario and its controllers, every input's name
and distribution, and the sampled values against each input's domain. A
problem raises :class:`SpecError`, whose text is one line naming the file and
the field::

    campaigns/x.toml: inputs.m0_ratio: unknown distribution 'gauss' (fixed, uniform, normal, loguniform, choice)
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from sitl.campaign.case import GAIN_INPUT, INPUTS, case_document, gain_input, with_controller_gains
from controller.estimation.base import DEFAULT_ESTIMATOR, ESTIMATORS, needs_sensors
from sitl.campaign.sampling import DESIGNS, Distribution, parse_distribution, sample
from sitl.physics.wind import WIND_LEVELS

__all__ = ["SpecError", "Criteria", "CampaignSpec", "load_spec", "canonical_hash"]

_TOP = {"name", "description", "scenario", "override", "controllers", "cases", "seed", "design", "duration",
        "rms_window_start", "inputs", "criteria", "run", "environment"}
WINDS = WIND_LEVELS  # Dryden intensities (sitl.physics.wind)


class SpecError(ValueError):
    """A bad spec: ``str()`` is ``"FILE: FIELD: what is wrong"``, one line.

    Attributes
    ----------
    source : str
        The spec file, as given.
    field : str
        The field, dotted (``inputs.m0_ratio``); empty for the file as a whole.
    message : str
        What is wrong.

    Examples
    --------
    >>> try:
    ...     load_spec("bad.toml")
    ... except SpecError as exc:
    ...     print(exc)
    bad.toml: inputs.m0_ratio: unknown distribution 'gauss' (fixed, uniform, normal, loguniform, choice)
    """

    def __init__(self, source: str, field_name: str, message: str) -> None:
        self.source, self.field, self.message = source, field_name, message
        super().__init__(f"{source}: {field_name}: {message}" if field_name else f"{source}: {message}")


@dataclass(frozen=True)
class Criteria:
    """Pass/fail bounds of one flight (``[criteria]``): every bound optional, ``None`` is not checked.

    Attributes
    ----------
    rms_max : float or None
        m: fail when the RMS of the position error's norm over the window is above it.
    max_error_max : float or None
        m: fail when the largest position error over the window is above it.
    tilt_max_deg : float or None
        deg: fail when the body z axis leaves the vertical by more, at any time.
    ground_ned : float or None
        m, NED down: a ground strike when the down position reaches it.
    settle_tol : float
        m: the band of the settled time (default 0.1).

    Examples
    --------
    >>> load_spec("campaigns/quick.toml").criteria.rms_max
    0.2
    """

    rms_max: float | None = None  # m, RMS of |position error| over t >= rms_window_start
    max_error_max: float | None = None  # m, max |position error| over t >= rms_window_start
    tilt_max_deg: float | None = None  # deg, max angle of the body z axis from the vertical, whole run
    ground_ned: float | None = None  # m, a ground strike when the down position reaches it (NED)
    settle_tol: float = 0.1  # m, |error| band of the settled time


@dataclass(frozen=True)
class CampaignSpec:
    """A checked campaign spec (``load_spec``): what to fly, over which cases, judged how.

    Attributes
    ----------
    name, description : str
        The spec's name (the results folder ``out/campaign/NAME``) and one line for the report.
    source, scenario_source : str
        The spec file, and the scenario (a shipped name or a resolved path).
    scenario_doc : Mapping
        The scenario TOML, parsed, with the spec's ``[override]`` merged.
    controllers : tuple of str
        What flies every case.
    cases, seed : int
        The number of cases; the seed of the design.
    design : str
        ``random``, ``lhs`` or ``sobol``.
    duration, rms_window_start : float
        s: each flight's length; where the window after the transient starts.
    inputs : Mapping of str to Distribution
        What varies, in the spec's order.
    criteria : Criteria
        Pass/fail of a flight.
    batch, flush_seconds
        Rows per Parquet part at most; a part at least this often (s).
    values : Mapping of str to numpy.ndarray
        The sampled values, ``(cases,)`` per input.

    Examples
    --------
    >>> spec = load_spec("campaigns/paper-envelope.toml")
    >>> names = spec.sampled_inputs  # the inputs drawn case by case, in the spec's order
    """

    name: str
    description: str
    source: str  # the spec file, as given
    scenario_source: str  # the scenario, shipped name or resolved path
    scenario_doc: Mapping[str, Any]  # the scenario TOML, parsed
    controllers: tuple[str, ...]
    cases: int
    seed: int
    design: str
    duration: float  # s
    rms_window_start: float  # s, after t0
    inputs: Mapping[str, Distribution]  # spec order
    criteria: Criteria
    batch: int  # rows per Parquet part (at most)
    flush_seconds: float  # a part at least this often while rows come in
    values: Mapping[str, np.ndarray] = field(repr=False, default_factory=dict)  # sampled, (cases,) each
    environment: Mapping[str, Any] = field(default_factory=dict)  # {estimator, sensors, wind, wind_mean_ned}; {}: none

    @property
    def sampled_inputs(self) -> list[str]:
        return [k for k, d in self.inputs.items() if not d.fixed]


def canonical_hash(obj) -> str:
    """sha256 of ``obj`` as canonical JSON (sorted keys, floats as repr), hex."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_plain).encode()).hexdigest()


def _plain(o):
    if isinstance(o, (tuple, np.ndarray)):
        return list(o)
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o))


def _scenario_doc(source: str, spec_dir: Path) -> tuple[str, dict]:
    from importlib import resources

    if source.endswith(".toml") or "/" in source:
        p = Path(source)
        if not p.is_absolute():
            p = spec_dir / p
        if not p.is_file():
            raise ValueError(f"no scenario file {p}")
        return str(p), tomllib.loads(p.read_text())
    res = resources.files("controller") / "scenarios" / f"{source}.toml"
    if not res.is_file():
        from controller.scenario import shipped_scenarios

        raise ValueError(f"no scenario {source!r} (shipped: {', '.join(shipped_scenarios())})")
    return source, tomllib.loads(res.read_text())


def _get(d: Mapping, key: str, kinds, src: str, prefix: str = "", default=None, required=False):
    name = prefix + key
    if key not in d:
        if required:
            raise SpecError(src, name, "missing")
        return default
    v = d[key]
    kinds = kinds if isinstance(kinds, tuple) else (kinds,)
    if not isinstance(v, kinds) or (isinstance(v, bool) and bool not in kinds):  # (a bool is an int)
        raise SpecError(src, name, f"expected {' or '.join(k.__name__ for k in kinds)}, got {v!r}")
    if isinstance(v, float) and not math.isfinite(v):
        raise SpecError(src, name, f"not finite: {v!r}")
    return v


def _unknown(d: Mapping, known: set, src: str, prefix: str = "") -> None:
    extra = sorted(set(d) - known)
    if extra:
        raise SpecError(src, prefix + extra[0], f"unknown field (known: {', '.join(sorted(known))})")


def _override(doc: dict, over: Mapping, src: str, where: str) -> None:
    """Deep-merge ``over`` into the scenario document ``doc``: tables merge, values replace; only keys
    the scenario has (so a misspelt one is an error naming it)."""
    for k, v in over.items():
        if k not in doc:
            raise SpecError(src, f"{where}.{k}", f"not in the scenario (it has: {', '.join(doc)})")
        if isinstance(doc[k], dict):
            if not isinstance(v, dict):
                raise SpecError(src, f"{where}.{k}", "a table (it is one in the scenario)")
            _override(doc[k], v, src, f"{where}.{k}")
        else:
            doc[k] = v


def _file_gains(path: str, spec_dir: Path, name: str, base: str, src: str, where: str) -> dict:
    """A preset's ``gains = "FILE"``: the file's table for ``name``, else for ``base``."""
    from controller.gains_file import GainsFileError, read_gains_file

    p = Path(path) if Path(path).is_absolute() else spec_dir / path
    try:
        tables = read_gains_file(p)
    except GainsFileError as e:
        raise SpecError(src, where, str(e)) from None
    for c in (name, base):
        if c in tables:
            return tables[c]
    raise SpecError(src, where, f"{p} has no table [{name}] or [{base}] (it has: {', '.join(tables)})")


def _controllers(d: Mapping, src: str, sc_doc: dict, scenario, spec_dir: Path = Path(".")) -> tuple[dict, list[str]]:
    """The campaign's controllers: names of the scenario's, or ``{name, from, label, gains}`` presets
    (added to a copy of the scenario document, which is returned); a preset's ``gains`` is a table of
    fields or a gains file (:mod:`controller.gains_file`, relative to the spec's folder)."""
    names = [c.name for c in scenario.controllers]
    raw = _get(d, "controllers", list, src, default=names)
    if not raw:
        raise SpecError(src, "controllers", "a non-empty list of controller names or presets")
    doc = json.loads(json.dumps(sc_doc))  # a deep copy (TOML data is JSON data)
    ctrls = []
    for i, c in enumerate(raw):
        where = f"controllers[{i}]"
        if isinstance(c, dict):
            _unknown(c, {"name", "from", "label", "gains"}, src, where + ".")
            name = _get(c, "name", str, src, where + ".", required=True)
            base = _get(c, "from", str, src, where + ".", default=name)
            label = _get(c, "label", str, src, where + ".")
            gains = _get(c, "gains", (dict, str), src, where + ".", default={})
            if isinstance(gains, str):
                gains = _file_gains(gains, spec_dir, name, base, src, where + ".gains")
            for k in gains:
                _get(gains, k, (int, float), src, f"{where}.gains.")
            if base not in names:
                raise SpecError(src, f"{where}.from" if "from" in c else f"{where}.name",
                                f"unknown controller {base!r} (scenario {scenario.name}: {', '.join(names)})")
            if name != base and name in names:
                raise SpecError(src, f"{where}.name", f"{name!r} is already a controller of the scenario")
            with_controller_gains(doc, base, gains, new_name=None if name == base else name, label=label)
        elif isinstance(c, str):
            name = c
            if name not in names:
                raise SpecError(src, where, f"unknown controller {name!r} (scenario {scenario.name}: {', '.join(names)})")
        else:
            raise SpecError(src, where, f"a controller name or a table {{name, from, label, gains}}, got {c!r}")
        if name in ctrls:
            raise SpecError(src, where, f"controller {name!r} is listed twice")
        ctrls.append(name)
    return doc, ctrls


def _flat_inputs(raw: Mapping, ctrls: list[str], src: str) -> dict:
    """``[inputs]`` with ``[inputs.gains.CONTROLLER]`` tables flattened to ``gains.CONTROLLER.FIELD``."""
    flat = {}
    for k, v in raw.items():
        if k != "gains":
            flat[k] = v
            continue
        if not isinstance(v, dict):
            raise SpecError(src, "inputs.gains", "a table of controllers, each a table of gains")
        for c, fields in v.items():
            if c not in ctrls:
                raise SpecError(src, f"inputs.gains.{c}", f"not a controller of this campaign ({', '.join(ctrls)})")
            if not isinstance(fields, dict):
                raise SpecError(src, f"inputs.gains.{c}", "a table of gains, e.g. k2 = { dist = \"uniform\", ... }")
            for f, dist in fields.items():
                flat[f"gains.{c}.{f}"] = dist
    return flat


def _check_controllers(doc: dict, ctrls: list[str], inputs: Mapping, src: str) -> None:
    """Every controller builds on a case's scenario (its module imports, its gains exist)."""
    from controller.scenario import make_controller, scenario_from_dict

    sc = scenario_from_dict(doc, src)
    for i, c in enumerate(ctrls):
        try:
            make_controller(sc, c, 0)
        except (ValueError, ImportError, AttributeError, TypeError) as e:
            sampled = [k for k in inputs if k.startswith(f"gains.{c}.")]
            raise SpecError(src, f"inputs.gains.{c}" if sampled else f"controllers[{i}]", str(e)) from None


def load_spec(path: str | Path, gains: str | Path | None = None) -> CampaignSpec:
    """Read and check a campaign spec: every field, the scenario, the inputs and their sampled values.

    Parameters
    ----------
    path : str or pathlib.Path
        The spec's TOML file; a relative scenario path in it starts at its folder.
    gains : str or pathlib.Path, optional
        A gains file (:mod:`controller.gains_file`) over the gains of the
        controllers it names (``vtol-sitl campaign --gains``).

    Returns
    -------
    CampaignSpec
        The spec, with the design drawn (``values``: one array of ``cases``
        values per input).

    Raises
    ------
    SpecError
        The file cannot be read, is not TOML, or has a bad field; the message
        is one line naming the file and the field.

    Examples
    --------
    >>> from sitl.campaign.spec import load_spec
    >>> spec = load_spec("campaigns/quick.toml")
    >>> spec.cases, spec.controllers
    (40, ('wang_su_paper', 'wang_su_repaired', 'se3', 'backstepping'))
    """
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
    return spec_from_dict(d, src, p.resolve().parent, gains=gains)


def _apply_gains_file(doc: dict, ctrls: list[str], path, src: str) -> None:
    from controller.gains_file import GainsFileError, check_gains, read_gains_file
    from controller.scenario import scenario_from_dict

    try:
        tables = read_gains_file(path)
        check_gains(scenario_from_dict(doc, src), tables, str(path), controllers=ctrls)
    except GainsFileError as e:
        raise SpecError(src, "--gains", str(e)) from None
    for c, table in tables.items():
        with_controller_gains(doc, c, table)


def _environment(d: Mapping, src: str) -> dict:
    """``[environment]``: what the controller flies on and the wind ({} when the table is absent)."""
    env = _get(d, "environment", dict, src, default=None)
    if env is None:
        return {}
    _unknown(env, {"estimator", "sensors", "wind", "wind_mean_ned"}, src, "environment.")
    est = _get(env, "estimator", str, src, "environment.", default=DEFAULT_ESTIMATOR)
    if est not in ESTIMATORS:
        raise SpecError(src, "environment.estimator", f"unknown estimator {est!r} ({', '.join(ESTIMATORS)})")
    sensors = _get(env, "sensors", bool, src, "environment.", default=needs_sensors(est))
    if needs_sensors(est) and not sensors:
        raise SpecError(src, "environment.sensors", f"the estimator {est!r} flies on the sensors: sensors = true")
    wind = _get(env, "wind", str, src, "environment.", default="none")
    if wind not in WINDS:
        raise SpecError(src, "environment.wind", f"unknown turbulence {wind!r} ({', '.join(WINDS)})")
    mean = _get(env, "wind_mean_ned", list, src, "environment.", default=[0.0, 0.0, 0.0])
    if len(mean) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                 for v in mean):
        raise SpecError(src, "environment.wind_mean_ned", f"three finite numbers (m/s, NED), got {mean!r}")
    return {"estimator": est, "sensors": bool(sensors), "wind": wind, "wind_mean_ned": [float(v) for v in mean]}


def spec_from_dict(d: Mapping, src: str = "<spec>", spec_dir: Path = Path("."), gains=None) -> CampaignSpec:
    """:func:`load_spec` on a parsed document (``spec_dir``: where relative scenario and gains paths start)."""
    from controller.scenario import scenario_from_dict

    _unknown(d, _TOP, src)
    sc_name = _get(d, "scenario", str, src, default="paper")
    try:
        sc_source, sc_doc = _scenario_doc(sc_name, spec_dir)
        scenario = scenario_from_dict(sc_doc, sc_source)
    except (ValueError, tomllib.TOMLDecodeError) as e:
        raise SpecError(src, "scenario", str(e)) from None
    if "override" in d:
        _override(sc_doc, _get(d, "override", dict, src), src, "override")
        try:
            scenario = scenario_from_dict(sc_doc, sc_source)
        except ValueError as e:
            raise SpecError(src, "override", str(e)) from None
    sc_doc, ctrls = _controllers(d, src, sc_doc, scenario, spec_dir)
    if gains is not None:
        _apply_gains_file(sc_doc, ctrls, gains, src)
    environment = _environment(d, src)
    cases = _get(d, "cases", int, src, required=True)
    if cases < 1:
        raise SpecError(src, "cases", f"must be at least 1, got {cases}")
    seed = _get(d, "seed", int, src, default=0)
    if seed < 0:
        raise SpecError(src, "seed", f"must be >= 0, got {seed}")
    design = _get(d, "design", str, src, default="lhs")
    if design not in DESIGNS:
        raise SpecError(src, "design", f"unknown design {design!r} ({', '.join(DESIGNS)})")
    duration = float(_get(d, "duration", (int, float), src, default=scenario.duration))
    if not duration > 0:
        raise SpecError(src, "duration", f"must be positive, got {duration:g}")
    steps = duration / scenario.control_dt
    if abs(steps - round(steps)) > 1e-6:
        raise SpecError(src, "duration", f"must be a whole number of control periods ({scenario.control_dt:g} s)")
    window = float(_get(d, "rms_window_start", (int, float), src, default=scenario.rms_window_start))
    if not 0 <= window < duration:
        raise SpecError(src, "rms_window_start", f"must be in [0, duration = {duration:g}) s, got {window:g}")

    raw_inputs = _flat_inputs(_get(d, "inputs", dict, src, default={}), ctrls, src)
    inputs: dict[str, Distribution] = {}
    for k, v in raw_inputs.items():
        if k not in INPUTS and gain_input(k) is None:
            raise SpecError(src, f"inputs.{k}", f"unknown input (known: {', '.join(INPUTS)}, gains.CONTROLLER.FIELD)")
        try:
            inputs[k] = parse_distribution(v)
        except ValueError as e:
            raise SpecError(src, f"inputs.{k}", str(e)) from None
        lo, hi = inputs[k].bounds()
        inp = INPUTS.get(k, GAIN_INPUT)
        for end in (lo, hi):
            if math.isfinite(end) and not inp.admits(end):
                unit = f" {inp.unit}" if inp.unit else ""
                raise SpecError(src, f"inputs.{k}", f"can give {end:g}{unit}, outside {inp.domain} ({inp.help})")

    wind_on = environment and (environment["wind"] != "none" or any(environment["wind_mean_ned"]))
    for k in ("dist_phase_sin", "dist_phase_cos"):
        if wind_on and k in inputs:  # sitl.physics.disturbances.WindDisturbance takes the phase-free model
            raise SpecError(src, f"inputs.{k}", "a phased disturbance cannot be flown in wind ([environment] wind)")

    crit = _get(d, "criteria", dict, src, default={})
    known_c = {"rms_max", "max_error_max", "tilt_max_deg", "ground_ned", "settle_tol"}
    _unknown(crit, known_c, src, "criteria.")
    cvals = {}
    for k in known_c:
        v = _get(crit, k, (int, float), src, "criteria.")
        if v is not None:
            if k != "ground_ned" and not v > 0:
                raise SpecError(src, f"criteria.{k}", f"must be positive, got {v:g}")
            cvals[k] = float(v)
    if "ground_ned" not in cvals and scenario.ground:
        cvals["ground_ned"] = scenario.ground_height_ned
    criteria = Criteria(**cvals)

    run = _get(d, "run", dict, src, default={})
    _unknown(run, {"batch", "flush_seconds"}, src, "run.")
    batch = _get(run, "batch", int, src, "run.", default=16)
    if batch < 1:
        raise SpecError(src, "run.batch", f"must be at least 1, got {batch}")
    flush = float(_get(run, "flush_seconds", (int, float), src, "run.", default=2.0))
    if not flush > 0:
        raise SpecError(src, "run.flush_seconds", f"must be positive, got {flush:g}")

    values = sample(inputs, design, cases, seed)
    for k, col in values.items():  # e.g. a truncated normal's tail, or a choice value
        inp = INPUTS.get(k, GAIN_INPUT)
        bad_v = [float(v) for v in col if not inp.admits(float(v))]
        if bad_v:
            raise SpecError(src, f"inputs.{k}", f"sampled {bad_v[0]:g}, outside {inp.domain}")
    try:  # the inputs fit the scenario (e.g. disturbance inputs need a harmonic disturbance)
        case0 = case_document(sc_doc, {k: float(v[0]) for k, v in values.items()}, duration=duration)
    except ValueError as e:
        raise SpecError(src, "inputs", str(e)) from None
    _check_controllers(case0, ctrls, inputs, src)

    name = _get(d, "name", str, src, default=Path(src).stem)
    return CampaignSpec(
        name=name, description=_get(d, "description", str, src, default=""), source=src,
        scenario_source=sc_source, scenario_doc=sc_doc, controllers=tuple(ctrls), cases=cases, seed=seed,
        design=design, duration=duration, rms_window_start=window, inputs=inputs, criteria=criteria,
        batch=batch, flush_seconds=flush, values=values, environment=environment,
    )
