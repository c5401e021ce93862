"""Whole uploads of checked MAVLink items -> the controller's requests, in local NED about home.

What the controller flies is :class:`controller.transport.wire.MissionItem`:
a kind, the MAVLink sequence number it came from, a position in NED about
home and up to two parameters. Geodetic positions go through
:mod:`link.geodesy`; latitude and longitude 0, 0 (or NaN) in a global frame
mean "here": the previous item's horizontal position (for the first, where
the vehicle is). A WAYPOINT or SPLINE_WAYPOINT with a hold time becomes the
waypoint and a LOITER_TIME there; DO_CHANGE_SPEED -1 (no change) is dropped,
-2 is the ``--cruise-speed`` when one was given. The home entry
(:func:`is_home_entry`) is kept for downloads but not flown. The items
without a position (NAV_DELAY, DO_JUMP, NAV_RETURN_TO_LAUNCH, the ignored
payload items) go where the previous item is: NAV_DELAY param1 seconds,
NAV_LOITER_TURNS param1 turns and param3 the signed radius (> 0 clockwise, as
MAVLink and PX4 have it), DO_JUMP param2 repeats and param1 the sequence
number jumped to (an item the controller is not given, the home entry or a
DO_CHANGE_SPEED -1, stands for the first item after it; a number past the
last one is INVALID_PARAM1: a jump out of the mission).

Range and ceiling are the capability table's
(:data:`~controller.autopilot.mission.capability.CAPABILITY` ``.limits``):
an item farther from home than ``max_range_m`` (horizontally) is refused
with INVALID_PARAM5_X or INVALID_PARAM6_Y (the axis it is farther along),
one higher than ``max_altitude_m`` or below home with INVALID_PARAM7. The
same range holds for fence vertices, circle centres and the return point,
and range and ceiling for rally points.

:func:`fence_to_wire` and :func:`rally_to_wire` turn a fence (mission type
FENCE, items checked by :func:`link.mission.checks.check_fence_item`) into a
:class:`~controller.transport.wire.FenceRequest` (consecutive polygon
vertices one zone, a circle one zone, the return point) and rally points
into a :class:`~controller.transport.wire.RallyRequest`. A polygon's
inclusion group (param2) is kept for downloads; the controller's rule for
several inclusion zones is :mod:`controller.autopilot.fence`'s.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import all as mavlink

from controller.autopilot.mission.capability import CAPABILITY, Capability, Frame, MissionLimits
from controller.model.enums import ItemKind
from controller.transport import wire
from link.geodesy import Home
from link.mission.checks import open_polygon, vertex_count
from link.mission.item import Item
from link.mission.mapping import FENCE_CIRCLE_COMMANDS, FENCE_INCLUSION_COMMANDS, FENCE_POLYGON_COMMANDS, FRAME_OF, \
    KIND_OF_COMMAND

__all__ = ["Conversion", "to_wire", "fence_to_wire", "rally_to_wire", "is_home_entry"]

M = mavlink
GLOBAL_ABS = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)


def is_home_entry(seq: int, item: Item) -> bool:
    """Item 0 as QGC WPL files and MAVProxy's ``wp load`` send home: a NAV_WAYPOINT in an AMSL global frame."""
    return seq == 0 and item.command == M.MAV_CMD_NAV_WAYPOINT and item.frame in GLOBAL_ABS


@dataclass
class Conversion:
    """The controller's request (when ``result`` is MAV_MISSION_ACCEPTED), or why not.

    ``request`` is a :class:`~controller.transport.wire.MissionRequest`
    (``items`` and ``cruise_speed`` are its content),
    :class:`~controller.transport.wire.FenceRequest` or
    :class:`~controller.transport.wire.RallyRequest`; ``plan_id`` a hash of
    it (the mission's id, 31 bits because StatusMsg carries it as an int32).
    """

    result: int
    items: list[wire.MissionItem] = field(default_factory=list)
    cruise_speed: float = 0.0  # m/s, 0: the controller's MPC_XY_CRUISE
    text: str = ""
    request: object | None = None
    plan_id: int = 0


def plan_id(body: bytes) -> int:
    """A content hash of an encoded request: never 0 (0 is "none")."""
    return (zlib.crc32(body) & 0x7FFFFFFF) or 1


def _ned(it: Item, home: Home, prev_ne: tuple[float, float] | None) -> tuple[float, float, float]:
    """The item's position in NED about home: a global "here" is ``prev_ne`` (None: no "here", 0, 0 is a place).

    A NaN altitude is home's.
    """
    frame = FRAME_OF[it.frame]
    if frame == Frame.LOCAL_NED:
        return float(it.lat), float(it.lon), float(it.alt) if math.isfinite(it.alt) else 0.0
    here = prev_ne is not None and ((math.isnan(it.lat) and math.isnan(it.lon)) or (it.lat == 0 and it.lon == 0))
    z = 0.0 if math.isnan(it.alt) else float(it.alt)
    alt_home = z - home.alt if frame == Frame.GLOBAL_AMSL else z
    n, e = prev_ne if here else home.to_ned(it.lat, it.lon, home.alt)[:2]
    return n, e, -alt_home


def _too_far(seq: int, n: float, e: float, limits: MissionLimits, what: str = "item") -> Conversion | None:
    far = math.hypot(n, e)
    if far <= limits.max_range_m:
        return None
    result = M.MAV_MISSION_INVALID_PARAM5_X if abs(n) >= abs(e) else M.MAV_MISSION_INVALID_PARAM6_Y
    return Conversion(result, text=f"{what} {seq} is {far / 1000:.1f} km from home, at most "
                                   f"{limits.max_range_m / 1000:g} km")


def to_wire(items: list[Item], home: Home, cruise: float, start_ne: tuple[float, float],
            capability: Capability = CAPABILITY) -> Conversion:
    """Convert a whole mission of items checked one by one (sequence = index), or refuse it.

    ``cruise`` is ``--cruise-speed`` (0: none), ``start_ne`` where the vehicle
    is (for a first item "here").
    """
    limits = capability.limits
    out: list[wire.MissionItem] = []
    jumps: list[int] = []  # indices into out of the DO_JUMPs, whose target seqs are mapped last
    prev_ne = start_ne
    for seq, it in enumerate(items):
        if is_home_entry(seq, it):
            continue
        kind = KIND_OF_COMMAND[it.command]
        spec = capability.spec(kind)
        p = it.params
        here = (prev_ne[0], prev_ne[1], 0.0)
        if kind == ItemKind.CHANGE_SPEED:
            if p[1] == -1.0 or (p[1] == -2.0 and cruise <= 0.0):
                continue  # "no change" (or "back to default" with no default of ours to give)
            speed = cruise if p[1] == -2.0 else float(p[1])
            out.append(wire.MissionItem(ItemKind.CHANGE_SPEED, seq, here, speed))
            continue
        if not spec.positional:
            param = float(p[0]) if kind == ItemKind.DELAY else float(p[1]) if kind == ItemKind.JUMP else 0.0
            if kind == ItemKind.JUMP:
                jumps.append(len(out))
            out.append(wire.MissionItem(kind, seq, here, param, param2=float(p[0]) if kind == ItemKind.JUMP else 0.0))
            continue
        n, e, d = _ned(it, home, prev_ne)
        if kind == ItemKind.LAND:
            d = 0.0  # down to the ground, wherever the item's altitude says
        refused = _too_far(seq, n, e, limits)
        if refused is not None:
            return refused
        if -d > limits.max_altitude_m:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"item {seq} is {-d:.0f} m above home, at most "
                                                                  f"{limits.max_altitude_m:g} m")
        if spec.altitude_needed and d > 0.0:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"item {seq} is below home")
        if kind == ItemKind.TAKEOFF and -d <= 0.0:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"takeoff item {seq} has no altitude")
        has_yaw = spec.params[3] is not None and math.isfinite(p[3])  # param4: the yaw, where the kind has one
        yaw = math.radians(p[3]) if has_yaw else 0.0
        param = float(p[0]) if kind in (ItemKind.LOITER_TIME, ItemKind.LOITER_TURNS) else 0.0
        param2 = float(p[2]) if kind == ItemKind.LOITER_TURNS else 0.0
        out.append(wire.MissionItem(kind, seq, (n, e, d), param, yaw, has_yaw, param2))
        if kind in (ItemKind.WAYPOINT, ItemKind.SPLINE_WAYPOINT) and p[0] > 0.0:
            out.append(wire.MissionItem(ItemKind.LOITER_TIME, seq, (n, e, d), float(p[0])))
        prev_ne = (n, e)
    for k in jumps:
        jump = out[k]
        target = next((w.seq for w in out if w.seq >= jump.param2), None)
        if target is None:
            return Conversion(M.MAV_MISSION_INVALID_PARAM1, text=f"jump {jump.seq} to item {jump.param2:g}: no item "
                                                                  f"flown there or after it")
        out[k] = wire.MissionItem(ItemKind.JUMP, jump.seq, jump.pos_ned, jump.param, param2=float(target))
    if len(out) > limits.max_items:
        return Conversion(M.MAV_MISSION_NO_SPACE, text=f"{len(out)} items, at most {limits.max_items}")
    mission_id = plan_id(wire.MissionRequest(0, tuple(out), cruise_speed=cruise).encode()) if out else 0
    return Conversion(M.MAV_MISSION_ACCEPTED, out, cruise, request=wire.MissionRequest(mission_id, tuple(out), cruise_speed=cruise),
                      plan_id=mission_id)


def fence_to_wire(items: list[Item], home: Home, capability: Capability = CAPABILITY) -> Conversion:
    """A whole fence of items checked one by one -> a FenceRequest, or why not (the module docstring)."""
    limits = capability.limits
    opened = open_polygon(items)
    if opened is not None:
        return Conversion(M.MAV_MISSION_ERROR, text=f"the fence ends after {opened[2]} of the {opened[1]} vertices "
                                                    f"of its last polygon")
    zones: list[tuple[bool, tuple[tuple[float, float], ...], float]] = []
    vertices: list[tuple[float, float]] = []
    ret = (math.nan, math.nan, math.nan)
    for seq, it in enumerate(items):
        n, e, d = _ned(it, home, None)
        refused = _too_far(seq, n, e, limits, "fence item")
        if refused is not None:
            return refused
        inclusion = it.command in FENCE_INCLUSION_COMMANDS
        if it.command in FENCE_POLYGON_COMMANDS:
            vertices.append((n, e))
            if len(vertices) == vertex_count(it):
                zones.append((inclusion, tuple(vertices), 0.0))
                vertices = []
        elif it.command in FENCE_CIRCLE_COMMANDS:
            zones.append((inclusion, ((n, e),), float(it.params[0])))
        else:  # the return point
            ret = (n, e, d)
    request = wire.FenceRequest(tuple(zones), ret)
    return Conversion(M.MAV_MISSION_ACCEPTED, request=request, plan_id=plan_id(request.encode()) if items else 0)


def rally_to_wire(items: list[Item], home: Home, capability: Capability = CAPABILITY) -> Conversion:
    """Rally points checked one by one -> a RallyRequest, or why not (range and ceiling)."""
    limits = capability.limits
    points = []
    for seq, it in enumerate(items):
        n, e, d = _ned(it, home, None)
        refused = _too_far(seq, n, e, limits, "rally point")
        if refused is not None:
            return refused
        if -d > limits.max_altitude_m:
            return Conversion(M.MAV_MISSION_INVALID_PARAM7, text=f"rally point {seq} is {-d:.0f} m above home, at "
                                                                  f"most {limits.max_altitude_m:g} m")
        points.append((n, e, d))
    request = wire.RallyRequest(tuple(points))
    return Conversion(M.MAV_MISSION_ACCEPTED, request=request, plan_id=plan_id(request.encode()) if items else 0)
