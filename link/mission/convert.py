"""A whole mission of checked MAVLink items -> the controller's items, in local NED about home.

What the controller flies is :class:`controller.transport.wire.MissionItem`:
a kind, the MAVLink sequence number it came from, a position in NED about
home and one parameter. Geodetic positions go through :mod:`link.geodesy`;
latitude and longitude 0, 0 (or NaN) in a global frame mean "here": the
previous item's horizontal position (for the first, where the vehicle is).
A WAYPOINT or SPLINE_WAYPOINT with a hold time becomes the waypoint and a
LOITER_TIME there; DO_CHANGE_SPEED -1 (no change) is dropped, -2 is the
``--cruise-speed`` when one was given. The home entry (:func:`is_home_entry`)
is kept for downloads but not flown.

Range and ceiling are the capability table's
(:data:`~controller.autopilot.mission.capability.CAPABILITY` ``.limits``):
an item farther from home than ``max_range_m`` (horizontally) is refused
with INVALID_PARAM5_X or INVALID_PARAM6_Y (the axis it is farther along),
one higher than ``max_altitude_m`` or below home with INVALID_PARAM7.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import all as mavlink

from controller.autopilot.mission.capability import CAPABILITY, Capability, Frame
from controller.model.enums import ItemKind
from controller.transport import wire
from link.geodesy import Home
from link.mission.item import Item
from link.mission.mapping import FRAME_OF, KIND_OF_COMMAND

__all__ = ["Conversion", "to_wire", "is_home_entry"]

M = mavlink
GLOBAL_ABS = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)


def is_home_entry(seq: int, item: Item) -> bool:
    """Item 0 as QGC WPL files and MAVProxy's ``wp load`` send home: a NAV_WAYPOINT in an AMSL global frame."""
    return seq == 0 and item.command == M.MAV_CMD_NAV_WAYPOINT and item.frame in GLOBAL_ABS


@dataclass
class Conversion:
    """The controller's items (when ``result`` is MAV_MISSION_ACCEPTED), or why not."""

    result: int
    items: list[wire.MissionItem] = field(default_factory=list)
    cruise_speed: float = 0.0  # m/s, 0: the controller's AP_CRUISE
    text: str = ""


def to_wire(items: list[Item], home: Home, cruise: float, start_ne: tuple[float, float],
            capability: Capability = CAPABILITY) -> Conversion:
    """Convert a whole mission of items checked one by one (sequence = index), or refuse it.

    ``cruise`` is ``--cruise-speed`` (0: none), ``start_ne`` where the vehicle
    is (for a first item "here").
    """
    limits = capability.limits
    out: list[wire.MissionItem] = []
    prev_ne = start_ne
    for seq, it in enumerate(items):
        if is_home_entry(seq, it):
            continue
        kind = KIND_OF_COMMAND[it.command]
        p = it.params
        if kind == ItemKind.CHANGE_SPEED:
            if p[1] == -1.0 or (p[1] == -2.0 and cruise <= 0.0):
                continue  # "no change" (or "back to default" with no default of ours to give)
            speed = cruise if p[1] == -2.0 else float(p[1])
            out.append(wire.MissionItem(ItemKind.CHANGE_SPEED, seq, (prev_ne[0], prev_ne[1], 0.0), speed))
            continue
        frame = FRAME_OF[it.frame]
        if frame == Frame.LOCAL_NED:
            n, e, d = float(it.lat), float(it.lon), float(it.alt) if math.isfinite(it.alt) else 0.0
        else:
            here = (math.isnan(it.lat) and math.isnan(it.lon)) or (it.lat == 0 and it.lon == 0)
            z = 0.0 if math.isnan(it.alt) else float(it.alt)
            alt_home = z - home.alt if frame == Frame.GLOBAL_AMSL else z
            n, e = prev_ne if here else home.to_ned(it.lat, it.lon, home.alt)[:2]
            d = -alt_home
        spec = capability.spec(kind)
        if kind == ItemKind.LAND:
            d = 0.0  # down to the ground, wherever the item's altitude says
        far = math.hypot(n, e)
        if far > limits.max_range_m:
            result = M.MAV_MISSION_INVALID_PARAM5_X if abs(n) >= abs(e) else M.MAV_MISSION_INVALID_PARAM6_Y
            return Conversion(result, text=f"item {seq} is {far / 1000:.1f} km from home, at most "
                                           f"{limits.max_range_m / 1000:g} km")
        if -d > limits.max_altitude_m:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"item {seq} is {-d:.0f} m above home, at most "
                                                                  f"{limits.max_altitude_m:g} m")
        if spec.altitude_needed and d > 0.0:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"item {seq} is below home")
        if kind == ItemKind.TAKEOFF and -d <= 0.0:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"takeoff item {seq} has no altitude")
        has_yaw = spec.params[3] is not None and math.isfinite(p[3])  # param4: the yaw, where the kind has one
        yaw = math.radians(p[3]) if has_yaw else 0.0
        param = float(p[0]) if kind == ItemKind.LOITER_TIME else 0.0
        out.append(wire.MissionItem(kind, seq, (n, e, d), param, yaw, has_yaw))
        if kind in (ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT) and p[0] > 0.0:
            out.append(wire.MissionItem(ItemKind.LOITER_TIME, seq, (n, e, d), float(p[0])))
        prev_ne = (n, e)
    if len(out) > limits.max_items:
        return Conversion(M.MAV_MISSION_NO_SPACE, text=f"{len(out)} items, at most {limits.max_items}")
    return Conversion(M.MAV_MISSION_ACCEPTED, out, cruise)
