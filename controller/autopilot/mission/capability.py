"""What the vehicle can fly, stated once: mission item kinds, their frames and parameters, and the limits.

Every part that judges a mission reads this table: the mission-file loader
(:mod:`link.mission_files`, before a flight), the MAVLink mission protocol
(:mod:`link.handlers.missions`, item by item as they arrive, with the
MAV_MISSION_RESULT of the first bad field) and the planner
(:mod:`controller.autopilot.mission.validate`, the whole mission against the
vehicle's position). The link maps MAVLink command and frame numbers onto
:class:`~controller.model.enums.ItemKind` and :class:`Frame`; nothing here
knows those numbers.

Parameters are numbered as a mission item carries them (``param1`` ..
``param4``; the position is separate), each with its unit and the values it
may take. NaN is "unset" where :attr:`ParamRange.allow_nan` says so (PX4's
convention: the vehicle's default, e.g. the heading along the leg); ``extra``
lists values outside the range that keep a meaning of their own (MAVLink's -1
"no change" of a speed).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

from controller.model.enums import ItemKind
from controller.transport.wire import MAX_MISSION_ITEMS

__all__ = ["Frame", "ParamRange", "ItemSpec", "MissionLimits", "Capability", "CAPABILITY", "MAX_MISSION_ITEMS"]

class Frame(enum.IntEnum):
    """Where an item's position is measured."""

    LOCAL_NED = 1  # x, y, z: north, east, down about home, m
    GLOBAL_RELATIVE = 2  # latitude, longitude (deg); altitude above home, m
    GLOBAL_AMSL = 3  # latitude, longitude (deg); altitude above mean sea level, m
    NONE = 4  # no position (a speed change)


POSITION_FRAMES = frozenset({Frame.LOCAL_NED, Frame.GLOBAL_RELATIVE, Frame.GLOBAL_AMSL})


@dataclass(frozen=True)
class ParamRange:
    """The values one item parameter may take."""

    name: str
    unit: str
    lo: float
    hi: float
    allow_nan: bool = False  # NaN: unset, the vehicle's default
    integer: bool = False
    extra: tuple[float, ...] = ()  # values outside [lo, hi] that mean something (MAVLink's -1)
    lo_open: bool = False  # (lo, hi] instead of [lo, hi]
    min_abs: float = 0.0  # |v| below this is refused (a signed radius: the sign is a direction, 0 is no circle)

    def accepts(self, v: float) -> bool:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return False
        if math.isnan(v):
            return self.allow_nan
        if v in self.extra:
            return True
        if not math.isfinite(v) or v > self.hi or v < self.lo or (self.lo_open and v == self.lo):
            return False
        if abs(v) < self.min_abs:
            return False
        return not self.integer or v == int(v)

    def describe(self) -> str:
        lo = "(" if self.lo_open else "["
        s = f"{self.name} in {lo}{self.lo:g}, {self.hi:g}] {self.unit}".rstrip()
        if self.min_abs > 0.0:
            s += f", |{self.name}| >= {self.min_abs:g}"
        if self.extra:
            s += " or " + ", ".join(f"{v:g}" for v in self.extra)
        if self.allow_nan:
            s += " (NaN: default)"
        return s


@dataclass(frozen=True)
class ItemSpec:
    """One item kind: its frames, its four parameters (None: ignored), and how its position may be given."""

    kind: ItemKind
    frames: frozenset[Frame]  # the frames it may be sent in
    params: tuple[ParamRange | None, ParamRange | None, ParamRange | None, ParamRange | None]
    positional: bool = True  # it has a position the vehicle flies to (else its x, y, z are not read)
    here_ok: bool = False  # NaN latitude and longitude: where the vehicle is (the previous item)
    altitude_needed: bool = True  # NaN altitude refused (LAND goes to the ground anyway)
    wire_param: int | None = None  # which parameter (1-4) travels as MissionItem.param
    doc: str = ""

    def bad_param(self, values) -> int:
        """The number (1-4) of the first parameter out of range, 0 when all are fine."""
        for i, (rng, v) in enumerate(zip(self.params, values), start=1):
            if rng is not None and not rng.accepts(v):
                return i
        return 0


@dataclass(frozen=True)
class MissionLimits:
    """What a mission may ask for, whole."""

    max_items: int = MAX_MISSION_ITEMS  # items
    max_range_m: float = 1000.0  # m, horizontal distance of any item from home
    max_altitude_m: float = 300.0  # m above home
    max_leg_m: float = 1000.0  # m, between consecutive targets; from the vehicle to the first: "unreachable"
    max_total_m: float = 20000.0  # m, the whole path
    max_hold_s: float = 3600.0  # s, LOITER_TIME and WAYPOINT hold
    max_speed: float = 15.0  # m/s, CHANGE_SPEED and the mission's cruise speed


@dataclass(frozen=True)
class Capability:
    """The item kinds the vehicle flies and the limits of a mission."""

    items: Mapping[ItemKind, ItemSpec]
    limits: MissionLimits = field(default_factory=MissionLimits)

    @classmethod
    def build(cls, limits: MissionLimits = MissionLimits()) -> "Capability":
        """The vehicle's item table under ``limits`` (the hold and speed ranges follow them)."""
        return cls(_table(limits), limits)

    def spec(self, kind) -> ItemSpec | None:
        """The spec of ``kind``, or None when the vehicle does not fly it."""
        try:
            return self.items.get(ItemKind(kind))
        except ValueError:
            return None


def _table(limits: MissionLimits) -> Mapping[ItemKind, ItemSpec]:
    hold = ParamRange("hold time", "s", 0.0, limits.max_hold_s)
    yaw = ParamRange("yaw", "deg", -360.0, 360.0, allow_nan=True)
    nav = POSITION_FRAMES
    specs = (
        ItemSpec(ItemKind.TAKEOFF, nav, (None, None, None, yaw), here_ok=True,
                 doc="climb vertically to the item's altitude (its north/east are not flown)"),
        ItemSpec(ItemKind.WAYPOINT, nav, (hold, None, None, yaw), wire_param=1,
                 doc="pass through smoothly; a hold time > 0 stops there that long"),
        ItemSpec(ItemKind.SPLINE_WAYPOINT, nav, (hold, None, None, None), wire_param=1,
                 doc="pass through smoothly"),
        ItemSpec(ItemKind.LOITER_TIME, nav, (ParamRange("loiter time", "s", 0.0, limits.max_hold_s), None, None, None),
                 wire_param=1, doc="fly there, stop and hold the given time"),
        ItemSpec(ItemKind.LAND, nav, (None, None, None, yaw), here_ok=True, altitude_needed=False,
                 doc="fly over the item at the current altitude, then descend to touchdown"),
        ItemSpec(ItemKind.CHANGE_SPEED, frozenset({Frame.NONE}) | nav,
                 (ParamRange("speed type", "", 0.0, 1.0, integer=True),
                  ParamRange("speed", "m/s", 0.0, limits.max_speed, extra=(-1.0, -2.0), lo_open=True),
                  None, None),
                 positional=False, wire_param=2, doc="cruise speed of the legs after it (-1: no change, -2: the default)"),
        ItemSpec(ItemKind.LOITER_UNLIM, nav, (None, None, None, yaw), here_ok=True,
                 doc="fly there and hold until the mission is moved on or another mode is chosen"),
        ItemSpec(ItemKind.LOITER_TURNS, nav,
                 (ParamRange("turns", "", 0.0, 100.0, lo_open=True), None,
                  ParamRange("radius", "m", -limits.max_range_m, limits.max_range_m, min_abs=1.0), None), here_ok=True,
                 wire_param=1,
                 doc="circle the point that many turns at the radius (> 0 clockwise, |radius| >= 1 m), then go on"),
        ItemSpec(ItemKind.DELAY, frozenset({Frame.NONE}) | nav,
                 (ParamRange("delay", "s", 0.0, limits.max_hold_s), None, None, None),
                 positional=False, wire_param=1, doc="hold where the vehicle is that long"),
        ItemSpec(ItemKind.JUMP, frozenset({Frame.NONE}) | nav,
                 (ParamRange("item", "", 0.0, 65535.0, integer=True),
                  ParamRange("repeat", "", 0.0, 100.0, integer=True), None, None),
                 positional=False, wire_param=2, doc="fly again from the given item, this many more times"),
        ItemSpec(ItemKind.RETURN, frozenset({Frame.NONE}) | nav, (None, None, None, None), positional=False,
                 doc="return to launch (or the closest rally point) and land: the mission ends here"),
        ItemSpec(ItemKind.IGNORED, frozenset({Frame.NONE}) | nav, (None, None, None, None), positional=False,
                 doc="a camera, gimbal or region-of-interest item: this vehicle has no payload, it flies on"),
    )
    return MappingProxyType({s.kind: s for s in specs})


#: The vehicle's capability: what the file loader, the mission protocol and the planner accept.
CAPABILITY = Capability.build()
