"""One item judged on its own (and, for a fence, against the items before it), with its MAV_MISSION_RESULT.

:func:`check_item` is asked by the mission protocol for every mission item as
it arrives (the result ends the upload) and by the mission-file loader before
a flight (the text names what is wrong). In order: the command
(MAV_MISSION_UNSUPPORTED), the frame (UNSUPPORTED_FRAME), param1..param4
(INVALID_PARAMn of the first one out of its range), then for a command with a
position (its kind is positional in the capability table) the position:
latitude or x (INVALID_PARAM5_X), longitude or y (INVALID_PARAM6_Y), altitude
(INVALID_PARAM7). NaN latitude and longitude both mean "here" where the kind
allows it; a NaN altitude is accepted where the kind needs none. NAV_DELAY's
time-of-day form (param1 -1, hour/minute/second in params 2-4) is refused
with INVALID_PARAM1 and says so: PX4 accepts it but flies no delay at all
(``MissionBlock::get_time_inside`` clamps the time to [0, 3600] s), so the
vehicle would not do what the item asks. Range and ceiling need the whole
mission in NED: :mod:`link.mission.convert`.

:func:`check_fence_item` and :func:`check_rally_item` judge the items of
mission types FENCE and RALLY, as PX4's ``MavlinkMissionManager`` does where
it checks and as MAVLink's results name it where PX4 does not: a command that
is not a fence item (or rally point) is UNSUPPORTED, a frame that is not
global UNSUPPORTED_FRAME (PX4 reads fence points and rally points in global
frames only); a latitude or longitude that is NaN or out of range is
INVALID_PARAM5_X / INVALID_PARAM6_Y, a return point's or rally point's
altitude that is not finite INVALID_PARAM7, a circle's radius (param1) that is
infinite INVALID_PARAM1 (any other radius is stored as sent, as PX4 takes it
from param1 with no check: 0, negative or NaN, it holds no point). A polygon's vertex count (param1,
rounded as PX4 rounds it) below 3 is MAV_MISSION_ERROR, PX4's answer (its
"Fence: too few vertices" check); so is a count that does not match: a vertex
whose polygon type or count differs from the polygon still open, another item
before the open polygon has all its vertices (and, on the whole fence, a
polygon left open at the end), or a second return point. Consecutive vertices
form one polygon, as in PX4 and QGroundControl.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from pymavlink.dialects.v20 import all as mavlink

from controller.autopilot.mission.capability import Frame
from link.mission.item import GLOBAL_FRAMES, Item
from link.mission.mapping import (
    FENCE_CIRCLE_COMMANDS,
    FENCE_COMMANDS,
    FENCE_POLYGON_COMMANDS,
    FRAME_OF,
    NAV_COMMANDS,
    RALLY_COMMAND,
    command_name,
    spec_of,
)

__all__ = ["ItemVerdict", "check_item", "check_fence_item", "check_rally_item", "open_polygon", "vertex_count",
           "result_name"]

M = mavlink
_INVALID_PARAM = (None, M.MAV_MISSION_INVALID_PARAM1, M.MAV_MISSION_INVALID_PARAM2, M.MAV_MISSION_INVALID_PARAM3,
                  M.MAV_MISSION_INVALID_PARAM4)


class ItemVerdict(NamedTuple):
    """A MAV_MISSION_RESULT and, unless accepted, why."""

    result: int
    text: str = ""

    @property
    def accepted(self) -> bool:
        return self.result == M.MAV_MISSION_ACCEPTED


def result_name(result: int) -> str:
    """``MAV_MISSION_...`` of a MAV_MISSION_RESULT number."""
    e = M.enums["MAV_MISSION_RESULT"].get(result)
    return e.name if e is not None else str(result)


def check_item(item: Item) -> ItemVerdict:
    """Whether the vehicle flies ``item`` (on its own): MAV_MISSION_ACCEPTED, or the result that refuses it."""
    spec = spec_of(item.command)
    if spec is None:
        return ItemVerdict(M.MAV_MISSION_UNSUPPORTED, f"{item.command_name} is not a command this vehicle flies")
    frame = FRAME_OF.get(item.frame)
    if frame not in spec.frames:
        return ItemVerdict(M.MAV_MISSION_UNSUPPORTED_FRAME, f"{item.command_name} in {item.frame_name} is not supported")
    if item.command == M.MAV_CMD_NAV_DELAY and item.params[0] == -1.0:
        return ItemVerdict(M.MAV_MISSION_INVALID_PARAM1, f"{item.command_name}: the time-of-day form (param1 -1) is "
                                                     "not supported; give param1 the delay in seconds")
    bad = spec.bad_param(item.params)
    if bad:
        value, rng = item.params[bad - 1], spec.params[bad - 1]
        return ItemVerdict(_INVALID_PARAM[bad], f"{item.command_name} param{bad} {value:g}: not a {rng.describe()}")
    if item.command not in NAV_COMMANDS:
        return ItemVerdict(M.MAV_MISSION_ACCEPTED)
    lat, lon, alt = item.lat, item.lon, item.alt
    if frame == Frame.LOCAL_NED:
        if not math.isfinite(lat):
            return ItemVerdict(M.MAV_MISSION_INVALID_PARAM5_X, f"{item.command_name}: x {lat} m is not finite")
        if not math.isfinite(lon):
            return ItemVerdict(M.MAV_MISSION_INVALID_PARAM6_Y, f"{item.command_name}: y {lon} m is not finite")
    elif math.isnan(lat) or math.isnan(lon):
        if not (spec.here_ok and math.isnan(lat) and math.isnan(lon)):
            which = (M.MAV_MISSION_INVALID_PARAM5_X, "latitude") if math.isnan(lat) else \
                (M.MAV_MISSION_INVALID_PARAM6_Y, "longitude")
            return ItemVerdict(which[0], f"{item.command_name}: no {which[1]} (NaN)")
    else:
        if not (math.isfinite(lat) and abs(lat) <= 90.0):
            return ItemVerdict(M.MAV_MISSION_INVALID_PARAM5_X, f"{item.command_name}: latitude {lat} out of range")
        if not (math.isfinite(lon) and abs(lon) <= 180.0):
            return ItemVerdict(M.MAV_MISSION_INVALID_PARAM6_Y, f"{item.command_name}: longitude {lon} out of range")
    if not math.isfinite(alt) and not (math.isnan(alt) and not spec.altitude_needed):
        return ItemVerdict(M.MAV_MISSION_INVALID_PARAM7, f"{item.command_name}: altitude {alt} is not finite")
    return ItemVerdict(M.MAV_MISSION_ACCEPTED)


# ---------------------------------------------------------------------------- fence and rally
_GLOBAL_2D = frozenset(f for f in GLOBAL_FRAMES if FRAME_OF.get(f) in (Frame.GLOBAL_RELATIVE, Frame.GLOBAL_AMSL))


def _where(item: Item, *, altitude: bool) -> ItemVerdict:
    """A fence or rally point's latitude, longitude and (``altitude``) altitude."""
    name = item.command_name
    if not (math.isfinite(item.lat) and abs(item.lat) <= 90.0):
        return ItemVerdict(M.MAV_MISSION_INVALID_PARAM5_X, f"{name}: latitude {item.lat} is not a latitude")
    if not (math.isfinite(item.lon) and abs(item.lon) <= 180.0):
        return ItemVerdict(M.MAV_MISSION_INVALID_PARAM6_Y, f"{name}: longitude {item.lon} is not a longitude")
    if altitude and not math.isfinite(item.alt):
        return ItemVerdict(M.MAV_MISSION_INVALID_PARAM7, f"{name}: altitude {item.alt} is not finite")
    return ItemVerdict(M.MAV_MISSION_ACCEPTED)


def vertex_count(item: Item) -> int:
    """A polygon vertex's param1 as PX4 reads it: ``(uint16_t)(param1 + 0.5f)`` (0 when not a count at all)."""
    v = item.params[0]
    return int(v + 0.5) if math.isfinite(v) and 0.0 <= v < 65535.0 else 0


def open_polygon(items) -> tuple[int, int, int] | None:
    """The polygon the last of ``items`` leaves open, as (command, vertex count, vertices so far), or None."""
    cur = None
    for it in items:
        if it.command in FENCE_POLYGON_COMMANDS:
            cur = (it.command, vertex_count(it), 1) if cur is None else (cur[0], cur[1], cur[2] + 1)
            if cur[2] >= cur[1]:
                cur = None
        else:
            cur = None
    return cur


def check_fence_item(item: Item, before=()) -> ItemVerdict:
    """Whether ``item`` may follow ``before`` in a fence (mission type FENCE); the module docstring lists the results."""
    name = item.command_name
    if item.command not in FENCE_COMMANDS:
        return ItemVerdict(M.MAV_MISSION_UNSUPPORTED, f"{name} is not a fence item")
    if item.frame not in _GLOBAL_2D:
        return ItemVerdict(M.MAV_MISSION_UNSUPPORTED_FRAME, f"{name} in {item.frame_name}: fence items are global")
    where = _where(item, altitude=item.command == M.MAV_CMD_NAV_FENCE_RETURN_POINT)
    if not where.accepted:
        return where
    if item.command in FENCE_CIRCLE_COMMANDS and math.isinf(item.params[0]):
        return ItemVerdict(M.MAV_MISSION_INVALID_PARAM1, f"{name}: radius {item.params[0]:g} m is not a radius")
    opened = open_polygon(before)
    if item.command in FENCE_POLYGON_COMMANDS:
        n = vertex_count(item)
        if n < 3:
            return ItemVerdict(M.MAV_MISSION_ERROR, f"{name}: a polygon needs 3 or more vertices, not {n}")
        if opened is not None and (opened[0], opened[1]) != (item.command, n):
            return ItemVerdict(M.MAV_MISSION_ERROR, f"{name} of a {n}-vertex polygon inside a {opened[1]}-vertex "
                                                f"{command_name(opened[0])} polygon ({opened[2]} vertices so far)")
        return ItemVerdict(M.MAV_MISSION_ACCEPTED)
    if opened is not None:
        return ItemVerdict(M.MAV_MISSION_ERROR, f"{name} after {opened[2]} of the {opened[1]} vertices of a polygon")
    if item.command == M.MAV_CMD_NAV_FENCE_RETURN_POINT and any(
            b.command == M.MAV_CMD_NAV_FENCE_RETURN_POINT for b in before):
        return ItemVerdict(M.MAV_MISSION_ERROR, "a fence has one return point, not two")
    return ItemVerdict(M.MAV_MISSION_ACCEPTED)


def check_rally_item(item: Item, before=()) -> ItemVerdict:
    """Whether ``item`` is a rally point the vehicle can return to (mission type RALLY)."""
    if item.command != RALLY_COMMAND:
        return ItemVerdict(M.MAV_MISSION_UNSUPPORTED, f"{item.command_name} is not a rally point")
    if item.frame not in _GLOBAL_2D:
        return ItemVerdict(M.MAV_MISSION_UNSUPPORTED_FRAME,
                       f"{item.command_name} in {item.frame_name}: rally points are global")
    return _where(item, altitude=True)
