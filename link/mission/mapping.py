"""MAVLink's numbers for what the vehicle flies: MAV_CMD <-> ItemKind, MAV_FRAME <-> Frame.

What each item kind accepts (its frames, parameter ranges, whether "here"
may stand for a position) and a mission's limits are the vehicle's one
capability table, :data:`controller.autopilot.mission.capability.CAPABILITY`;
this module only names them in MAVLink numbers, in both directions.
"""

from __future__ import annotations

from types import MappingProxyType

from pymavlink.dialects.v20 import all as mavlink

from controller.autopilot.mission.capability import CAPABILITY, Frame, ItemSpec
from controller.model.enums import ItemKind

__all__ = ["KIND_OF_COMMAND", "COMMAND_OF_KIND", "FRAME_OF", "NAV_COMMANDS", "spec_of"]

#: MAV_CMD -> the item kind it is flown as.
KIND_OF_COMMAND = MappingProxyType({
    mavlink.MAV_CMD_NAV_TAKEOFF: ItemKind.TAKEOFF,
    mavlink.MAV_CMD_NAV_WAYPOINT: ItemKind.WAYPOINT,
    mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT: ItemKind.SPLINE_WAYPOINT,
    mavlink.MAV_CMD_NAV_LOITER_TIME: ItemKind.LOITER_TIME,
    mavlink.MAV_CMD_NAV_LAND: ItemKind.LAND,
    mavlink.MAV_CMD_DO_CHANGE_SPEED: ItemKind.CHANGE_SPEED,
})
#: ItemKind -> its MAV_CMD.
COMMAND_OF_KIND = MappingProxyType({kind: cmd for cmd, kind in KIND_OF_COMMAND.items()})

#: MAV_FRAME -> the capability's frame (the _INT frames are the same frames).
FRAME_OF = MappingProxyType({
    mavlink.MAV_FRAME_LOCAL_NED: Frame.LOCAL_NED,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: Frame.GLOBAL_RELATIVE,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE,
    mavlink.MAV_FRAME_GLOBAL: Frame.GLOBAL_AMSL,
    mavlink.MAV_FRAME_GLOBAL_INT: Frame.GLOBAL_AMSL,
    mavlink.MAV_FRAME_MISSION: Frame.NONE,
})

#: The navigation commands (MAV_CMD_NAV_*): their x, y, z are the position flown to.
NAV_COMMANDS = frozenset(c for c in KIND_OF_COMMAND if mavlink.enums["MAV_CMD"][c].name.startswith("MAV_CMD_NAV_"))


def spec_of(command: int) -> ItemSpec | None:
    """The capability of MAV_CMD ``command``, or None when the vehicle does not fly it."""
    kind = KIND_OF_COMMAND.get(command)
    return None if kind is None else CAPABILITY.spec(kind)
