"""One mission item judged on its own against the capability table, with its MAV_MISSION_RESULT.

:func:`check_item` is asked by the mission protocol for every item as it
arrives (the result ends the upload) and by the mission-file loader before a
flight (the text names what is wrong). In order: the command
(MAV_MISSION_UNSUPPORTED), the frame (UNSUPPORTED_FRAME), param1..param4
(INVALID_PARAMn of the first one out of its range), then for a navigation
command its position: latitude or x (INVALID_PARAM5_X), longitude or y
(INVALID_PARAM6_Y), altitude (INVALID_PARAM7). NaN latitude and longitude
both mean "here" where the kind allows it; a NaN altitude is accepted where
the kind needs none. Range and ceiling need the whole mission in NED:
:mod:`link.mission.convert`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from pymavlink.dialects.v20 import all as mavlink

from controller.autopilot.mission.capability import Frame
from link.mission.item import Item
from link.mission.mapping import FRAME_OF, NAV_COMMANDS, spec_of

__all__ = ["Verdict", "check_item", "result_name"]

M = mavlink
_INVALID_PARAM = (None, M.MAV_MISSION_INVALID_PARAM1, M.MAV_MISSION_INVALID_PARAM2, M.MAV_MISSION_INVALID_PARAM3,
                  M.MAV_MISSION_INVALID_PARAM4)


class Verdict(NamedTuple):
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


def check_item(item: Item) -> Verdict:
    """Whether the vehicle flies ``item`` (on its own): MAV_MISSION_ACCEPTED, or the result that refuses it."""
    spec = spec_of(item.command)
    if spec is None:
        return Verdict(M.MAV_MISSION_UNSUPPORTED, f"{item.command_name} is not a command this vehicle flies")
    frame = FRAME_OF.get(item.frame)
    if frame not in spec.frames:
        return Verdict(M.MAV_MISSION_UNSUPPORTED_FRAME, f"{item.command_name} in {item.frame_name} is not supported")
    bad = spec.bad_param(item.params)
    if bad:
        value, rng = item.params[bad - 1], spec.params[bad - 1]
        return Verdict(_INVALID_PARAM[bad], f"{item.command_name} param{bad} {value:g}: not a {rng.describe()}")
    if item.command not in NAV_COMMANDS:
        return Verdict(M.MAV_MISSION_ACCEPTED)
    lat, lon, alt = item.lat, item.lon, item.alt
    if frame == Frame.LOCAL_NED:
        if not math.isfinite(lat):
            return Verdict(M.MAV_MISSION_INVALID_PARAM5_X, f"{item.command_name}: x {lat} m is not finite")
        if not math.isfinite(lon):
            return Verdict(M.MAV_MISSION_INVALID_PARAM6_Y, f"{item.command_name}: y {lon} m is not finite")
    elif math.isnan(lat) or math.isnan(lon):
        if not (spec.here_ok and math.isnan(lat) and math.isnan(lon)):
            which = (M.MAV_MISSION_INVALID_PARAM5_X, "latitude") if math.isnan(lat) else \
                (M.MAV_MISSION_INVALID_PARAM6_Y, "longitude")
            return Verdict(which[0], f"{item.command_name}: no {which[1]} (NaN)")
    else:
        if not (math.isfinite(lat) and abs(lat) <= 90.0):
            return Verdict(M.MAV_MISSION_INVALID_PARAM5_X, f"{item.command_name}: latitude {lat} out of range")
        if not (math.isfinite(lon) and abs(lon) <= 180.0):
            return Verdict(M.MAV_MISSION_INVALID_PARAM6_Y, f"{item.command_name}: longitude {lon} out of range")
    if not math.isfinite(alt) and not (math.isnan(alt) and not spec.altitude_needed):
        return Verdict(M.MAV_MISSION_INVALID_PARAM7, f"{item.command_name}: altitude {alt} is not finite")
    return Verdict(M.MAV_MISSION_ACCEPTED)
