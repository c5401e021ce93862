"""Parameters as dataclass fields: a default, the name a ground station sees, bounds and a unit.

A settings or gains dataclass declares each tunable field with :func:`param`
(a control law's gains, the flight and failsafe settings such as
``GF_ACTION`` and ``BAT_LOW_THR``, the simulator's battery and ``SIM_*``
settings alike); :func:`param_table` turns the class into the parameter table
the MAVLink adapter serves (names of at most 16 characters, MAVLink's
``param_id``), and :func:`with_param` sets one by name with its bounds
checked, returning a new frozen instance. :func:`check_fields` refuses a
parameters dataclass whose numbers are not finite or have the wrong sign.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

__all__ = ["param", "ParamSpec", "param_table", "with_param", "check_fields"]


def param(default: float, name: str, lo: float, hi: float, unit: str = "", doc: str = "",
          integer: bool = False) -> Any:
    """A parameter field: default value, ground-station name, bounds (inclusive), unit; ``integer`` for a choice."""
    if len(name) > 16:
        raise ValueError(f"parameter name {name!r} is longer than 16 characters")
    return dataclasses.field(
        default=default, metadata={"param": name, "lo": lo, "hi": hi, "unit": unit, "doc": doc, "integer": integer}
    )


@dataclass(frozen=True)
class ParamSpec:
    """One row of a parameter table: what :func:`param` declared for a field."""

    name: str  # ground-station name, <= 16 chars
    field: str  # dataclass field
    lo: float
    hi: float
    unit: str
    doc: str
    integer: bool = False  # a whole number (an option), still sent as REAL32


def param_table(params_type) -> tuple[ParamSpec, ...]:
    """The parameters of a parameters dataclass, in field order."""
    out = []
    for f in dataclasses.fields(params_type):
        md = f.metadata
        if "param" in md:
            out.append(ParamSpec(md["param"], f.name, md["lo"], md["hi"], md["unit"], md["doc"],
                                 md.get("integer", False)))
    return tuple(out)


def with_param(params, name: str, value: float):
    """Return the parameters dataclass ``params`` with parameter ``name`` set to ``value``.

    Raises ``KeyError`` for an unknown name and ``ValueError`` for a value
    that is not finite or out of bounds; ``params`` is never modified.
    """
    for spec in param_table(type(params)):
        if spec.name == name:
            if not math.isfinite(value):
                raise ValueError(f"{name}: {value} is not finite")
            if not spec.lo <= value <= spec.hi:
                raise ValueError(f"{name}: {value} outside [{spec.lo}, {spec.hi}] {spec.unit}".rstrip())
            if spec.integer and value != int(value):
                raise ValueError(f"{name}: {value} is not a whole number")
            return dataclasses.replace(params, **{spec.field: float(value)})
    raise KeyError(name)


def check_fields(obj, *, signed: tuple[str, ...] = (), positive: tuple[str, ...] = ()) -> None:
    """Refuse a parameters dataclass whose numbers are not finite or have the wrong sign.

    Every field holding a number or a tuple of numbers must be finite; it must
    also be ``>= 0`` unless named in ``signed``, and ``> 0`` when named in
    ``positive``. The ``ValueError`` names the class and the field. Fields
    holding anything else (strings, nested dataclasses) are left to the class.
    """
    cls = type(obj).__name__
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        items = value if isinstance(value, tuple) else (value,)
        if not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in items) or not items:
            continue
        for a in items:
            if not math.isfinite(a):
                raise ValueError(f"{cls}.{f.name}: {a!r} is not a finite number")
            if f.name in positive and not a > 0:
                raise ValueError(f"{cls}.{f.name}: {a!r} must be positive")
            if f.name not in signed and a < 0:
                raise ValueError(f"{cls}.{f.name}: {a!r} must not be negative")
