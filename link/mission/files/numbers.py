"""Numbers in mission files: the shortest text that reads back to the same float, and JSON's null for NaN."""

from __future__ import annotations

import math

from link.mission.files.model import MissionFileError

__all__ = ['wpl_number', 'json_number', 'plan_number']


def wpl_number(v: float) -> str:
    """``v`` as a WPL column: an integer when it is one, else the shortest repr."""
    v = float(v)
    if v == 0.0:
        return "0"  # also folds -0.0
    if math.isfinite(v) and v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def json_number(v: float):
    """``v`` as a .plan holds it: null for NaN, an integer when it is one; an infinity is refused."""
    v = float(v)
    if math.isnan(v):
        return None  # QGroundControl writes NaN as null
    if not math.isfinite(v):
        raise MissionFileError(f"{v}: not a number a .plan can hold")
    if v == int(v) and abs(v) < 1e15:
        return int(v)
    return v


def plan_number(value, where: str, *, nullable: bool = False) -> float:
    """A number read from a .plan (``nullable``: null is NaN); anything else is refused."""
    if value is None and nullable:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionFileError(f"{where}: {value!r} is not a number")
    return float(value)
