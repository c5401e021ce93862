"""A gains file: controller gains in a TOML file of their own, applied over a scenario's.

``vtol-sitl tune`` writes one (its best parameters); ``vtol-sitl fly``, ``up``,
``campaign``, ``paper``, ``python -m controller`` and :class:`sitl.api.Vehicle`
take one (``--gains FILE`` / ``gains=``). One table per controller of the
scenario (``[[controllers]]`` name), one key per field of its gains dataclass
(the names of the scenario's ``[gains.*]`` tables), in the field's unit::

    # vtol-sitl tune campaigns/tune-paper.toml: trial 17
    [wang_su_repaired]
    w0_z = 31.2        # rad/s, translational ESO bandwidth, z
    k2 = 4.05          # 1/s, backstepping gain k2 (31)

A field not listed keeps the scenario's value. :func:`read_gains_file` checks
the layout and that every value is a finite number; :func:`check_gains`
checks the names and the declared bounds (:func:`controller.params.param`)
against a scenario; both raise :class:`GainsFileError`, one line naming the
file and the field. :func:`apply_gains` returns the scenario with the gains in
force.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import tomllib
from pathlib import Path
from typing import Mapping

__all__ = ["GainsFileError", "read_gains_file", "check_gains", "apply_gains", "gains_class", "format_gains_file",
           "write_gains_file"]

Gains = Mapping[str, Mapping[str, float]]  # controller name -> field -> value


class GainsFileError(ValueError):
    """A gains file that cannot be used: ``str()`` is ``"FILE: CONTROLLER.FIELD: what is wrong"``."""


def read_gains_file(path: str | Path) -> dict[str, dict[str, float]]:
    """``{controller: {field: value}}`` from a gains file (layout checked, not the names: :func:`check_gains`)."""
    src = str(path)
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise GainsFileError(f"{src}: {e.strerror or e}") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise GainsFileError(f"{src}: not TOML: {e}") from None
    if not doc:
        raise GainsFileError(f"{src}: no controller table (e.g. [wang_su_repaired] with w0_z = 20.0)")
    out: dict[str, dict[str, float]] = {}
    for ctrl, table in doc.items():
        if not isinstance(table, dict):
            raise GainsFileError(f"{src}: {ctrl}: a table of gains per controller ([{ctrl}] then FIELD = VALUE)")
        out[ctrl] = {}
        for k, v in table.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise GainsFileError(f"{src}: {ctrl}.{k}: expected a finite number, got {v!r}")
            out[ctrl][k] = float(v)
    return out


def gains_class(spec) -> type:
    """The gains dataclass of a :class:`controller.scenario.ControllerSpec` (its module imported)."""
    return getattr(importlib.import_module(spec.module), spec.gains_class)


def check_gains(scenario, gains: Gains, source: str = "<gains>", controllers=None) -> None:
    """Every controller of ``gains`` is one of ``scenario``'s (or of ``controllers``, names), every field one
    of its gains dataclass, every value inside the field's declared bounds."""
    from controller.params import param_table

    known = [c.name for c in scenario.controllers]
    allowed = known if controllers is None else [c for c in controllers if c in known]
    for ctrl, table in gains.items():
        if ctrl not in allowed:
            raise GainsFileError(f"{source}: {ctrl}: not a controller here ({', '.join(allowed)})")
        cls = gains_class(scenario.controller(ctrl))
        specs = {p.field: p for p in param_table(cls)}
        fields = {f.name for f in dataclasses.fields(cls)}
        for k, v in table.items():
            if k not in fields:
                raise GainsFileError(f"{source}: {ctrl}.{k}: not a field of {cls.__name__} ({', '.join(sorted(fields))})")
            p = specs.get(k)
            if p is not None and not p.lo <= v <= p.hi:
                raise GainsFileError(f"{source}: {ctrl}.{k}: {v:g} outside its declared bounds "
                                     f"[{p.lo:g}, {p.hi:g}] {p.unit}".rstrip())


def apply_gains(scenario, gains: Gains, source: str = "<gains>"):
    """``scenario`` with ``gains`` over its controllers' (checked first: :func:`check_gains`)."""
    check_gains(scenario, gains, source)
    ctrls = tuple(
        dataclasses.replace(c, gains={**dict(c.gains), **gains[c.name]}) if c.name in gains else c
        for c in scenario.controllers)
    return dataclasses.replace(scenario, controllers=ctrls)


def format_gains_file(gains: Gains, header: str = "", classes: Mapping[str, type] | None = None) -> str:
    """The text of a gains file; ``classes`` (controller -> gains dataclass) adds each field's unit and doc."""
    from controller.params import param_table

    lines = [f"# {h}" for h in header.splitlines()] if header else []
    for ctrl, table in gains.items():
        specs = {p.field: p for p in param_table(classes[ctrl])} if classes and ctrl in classes else {}
        lines += ["" if lines else None, f"[{ctrl}]"]
        for k, v in table.items():
            p = specs.get(k)
            note = f"  # {p.unit + ', ' if p.unit else ''}{p.doc} ({p.name})" if p else ""
            lines.append(f"{k} = {float(v)!r}{note}")
    return "\n".join(x for x in lines if x is not None) + "\n"


def write_gains_file(path: str | Path, gains: Gains, header: str = "", classes=None) -> Path:
    """Write :func:`format_gains_file` to ``path`` (atomically); returns it."""
    import os

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(format_gains_file(gains, header, classes))
    os.replace(tmp, path)
    return path
