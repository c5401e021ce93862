"""One mission item as MAVLink carries it: the link's only mission item type.

The mission-file loader (:mod:`link.mission.files`), the mission protocol
(:mod:`link.handlers.missions`: upload, download, the store) and the ground
station (:mod:`link.gcs`) all hold missions as :class:`Item` tuples, in the
float form of MISSION_ITEM: latitude and longitude in degrees. Float64
degrees hold every MISSION_ITEM_INT degE7 value exactly (``round(x / 1e7 *
1e7) == x`` for every int32 ``x``), so an item received as MISSION_ITEM_INT
goes back out bit-identical, and one received as MISSION_ITEM too.

How x and y travel depends on the frame (the MAVLink message definitions):
global frames carry latitude/longitude (MISSION_ITEM_INT: degE7), local
frames metres (MISSION_ITEM_INT: metres x 1e4), other frames params 5 and 6
as they are. Command and frame numbers are pymavlink's, from its MAVLink 2
``all`` dialect, so a message built here carries ``mission_type`` and packs
with any MAVLink 2 connection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import all as mavlink

__all__ = ["Item", "GLOBAL_FRAMES", "RELATIVE_ALT_FRAMES", "LOCAL_FRAMES", "MISSION"]

MISSION = mavlink.MAV_MISSION_TYPE_MISSION

#: Frames whose x/y are latitude/longitude in degrees (MISSION_ITEM_INT: degE7).
GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
#: Frames whose altitude is relative to home.
RELATIVE_ALT_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
#: Frames whose x/y/z are metres (MISSION_ITEM_INT: x, y in metres x 1e4).
LOCAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_LOCAL_ENU,
        mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_NED,
        mavlink.MAV_FRAME_BODY_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_LOCAL_FLU,
    }
)
_INT32 = (-(2**31), 2**31 - 1)


def _to_int(v: float, scale: float) -> int:
    """``v * scale`` as MISSION_ITEM_INT's int32 (NaN, "unset", as 0)."""
    if not math.isfinite(v):
        return 0
    return max(_INT32[0], min(_INT32[1], round(v * scale)))


@dataclass(frozen=True)
class Item:
    """One mission item: the MISSION_ITEM fields but the sequence number and target.

    For a global frame ``lat``/``lon`` are degrees and ``alt`` metres (above
    home for a relative-altitude frame, above mean sea level otherwise); for
    a local frame they are x, y, z in metres; for other frames they are
    params 5-7. ``autocontinue`` and ``current`` are kept as received (files
    give True/False, equal to 1/0).
    """

    command: int  # MAV_CMD
    frame: int  # MAV_FRAME
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # param1..param4
    lat: float = 0.0  # deg (x, param5)
    lon: float = 0.0  # deg (y, param6)
    alt: float = 0.0  # m (z, param7)
    autocontinue: int = 1
    current: int = 0

    @property
    def command_name(self) -> str:
        entry = mavlink.enums["MAV_CMD"].get(self.command)
        return entry.name if entry is not None else f"command {self.command}"

    @property
    def frame_name(self) -> str:
        entry = mavlink.enums["MAV_FRAME"].get(self.frame)
        return entry.name if entry is not None else f"frame {self.frame}"

    def params7(self) -> list[float]:
        """The seven MAVLink parameters (param1..param4, x, y, z)."""
        return [*self.params, self.lat, self.lon, self.alt]

    # ------------------------------------------------------------ the wire
    def xy_int(self) -> tuple[int, int]:
        """x and y as MISSION_ITEM_INT carries them (degE7, metres x 1e4 or as they are)."""
        scale = 1e7 if self.frame in GLOBAL_FRAMES else 1e4 if self.frame in LOCAL_FRAMES else 1.0
        return _to_int(self.lat, scale), _to_int(self.lon, scale)

    def to_int(self, seq: int, target_system: int = 1, target_component: int = 1,
               mission_type: int = MISSION) -> "mavlink.MAVLink_mission_item_int_message":
        """This item as the MISSION_ITEM_INT of sequence number ``seq``."""
        x, y = self.xy_int()
        return mavlink.MAVLink_mission_item_int_message(
            target_system, target_component, seq, self.frame, self.command, int(self.current),
            int(self.autocontinue), *self.params, x, y, self.alt, mission_type)

    def to_float(self, seq: int, target_system: int = 1, target_component: int = 1,
                 mission_type: int = MISSION) -> "mavlink.MAVLink_mission_item_message":
        """This item as the (legacy) MISSION_ITEM of sequence number ``seq``."""
        return mavlink.MAVLink_mission_item_message(
            target_system, target_component, seq, self.frame, self.command, int(self.current),
            int(self.autocontinue), *self.params, float(self.lat), float(self.lon), self.alt, mission_type)

    @classmethod
    def from_message(cls, msg) -> "Item":
        """The item a received MISSION_ITEM_INT or MISSION_ITEM carries."""
        x, y = float(msg.x), float(msg.y)
        if msg.get_type() == "MISSION_ITEM_INT":
            if msg.frame in GLOBAL_FRAMES:
                x, y = x / 1e7, y / 1e7
            elif msg.frame in LOCAL_FRAMES:
                x, y = x / 1e4, y / 1e4
        return cls(int(msg.command), int(msg.frame),
                   (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)),
                   x, y, float(msg.z), int(msg.autocontinue), int(msg.current))
