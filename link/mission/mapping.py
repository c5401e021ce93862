"""MAVLink's numbers for what the vehicle flies: MAV_CMD <-> ItemKind, MAV_FRAME <-> Frame, and the fence and rally commands.

What each item kind accepts (its frames, parameter ranges, whether "here"
may stand for a position) and a mission's limits are the vehicle's one
capability table, :data:`controller.autopilot.mission.capability.CAPABILITY`;
this module only names them in MAVLink numbers, in both directions.

Several commands may be flown as one kind (PX4 is the model, its
``MavlinkMissionManager::parse_mavlink_mission_item`` and navigator):

- NAV_VTOL_TAKEOFF and NAV_VTOL_LAND are flown as their multicopter
  equivalents NAV_TAKEOFF and NAV_LAND (a multicopter "VTOL" never
  transitions; PX4 does the same on a rotary-wing vehicle);
- the payload commands a QGroundControl survey or corridor scan, or its
  camera section, may emit are IGNORED (flown past): this vehicle has no
  camera, gimbal or trigger. Among them MAV_CMD_CONDITION_GATE, which
  QGroundControl writes at a transect's entry and exit where the firmware
  lists it: the gate lies on the straight leg to the next waypoint and only
  tells a camera where to start, so flying past it is flying the leg.

:data:`COMMAND_OF_KIND` gives the one command each kind is written as (the
first above). Fence items (mission type FENCE) and rally points (RALLY) are
not mission items: :data:`FENCE_COMMANDS`, :data:`RALLY_COMMAND`.
"""

from __future__ import annotations

from types import MappingProxyType

from pymavlink.dialects.v20 import all as mavlink

from controller.autopilot.mission.capability import CAPABILITY, Frame, ItemSpec
from controller.model.enums import ItemKind

__all__ = ["KIND_OF_COMMAND", "COMMAND_OF_KIND", "IGNORED_COMMANDS", "FRAME_OF", "NAV_COMMANDS", "FENCE_COMMANDS",
           "FENCE_POLYGON_COMMANDS", "FENCE_CIRCLE_COMMANDS", "FENCE_INCLUSION_COMMANDS", "RALLY_COMMAND",
           "command_name", "spec_of"]

M = mavlink

#: Payload (and survey gate) commands: accepted, flown past, announced once per upload.
IGNORED_COMMANDS = (
    M.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
    M.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
    M.MAV_CMD_IMAGE_START_CAPTURE,
    M.MAV_CMD_IMAGE_STOP_CAPTURE,
    M.MAV_CMD_DO_DIGICAM_CONTROL,
    M.MAV_CMD_DO_TRIGGER_CONTROL,
    M.MAV_CMD_DO_MOUNT_CONTROL,
    M.MAV_CMD_DO_MOUNT_CONFIGURE,
    M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
    M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
    M.MAV_CMD_VIDEO_START_CAPTURE,
    M.MAV_CMD_VIDEO_STOP_CAPTURE,
    M.MAV_CMD_DO_SET_ROI_LOCATION,
    M.MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET,
    M.MAV_CMD_DO_SET_ROI_NONE,
    M.MAV_CMD_DO_SET_ROI,
    M.MAV_CMD_SET_CAMERA_MODE,
    M.MAV_CMD_SET_CAMERA_ZOOM,
    M.MAV_CMD_SET_CAMERA_FOCUS,
    M.MAV_CMD_CONDITION_GATE,
)

#: MAV_CMD -> the item kind it is flown as.
KIND_OF_COMMAND = MappingProxyType({
    M.MAV_CMD_NAV_TAKEOFF: ItemKind.TAKEOFF,
    M.MAV_CMD_NAV_VTOL_TAKEOFF: ItemKind.TAKEOFF,
    M.MAV_CMD_NAV_WAYPOINT: ItemKind.WAYPOINT,
    M.MAV_CMD_NAV_SPLINE_WAYPOINT: ItemKind.SPLINE_WAYPOINT,
    M.MAV_CMD_NAV_LOITER_TIME: ItemKind.LOITER_TIME,
    M.MAV_CMD_NAV_LAND: ItemKind.LAND,
    M.MAV_CMD_NAV_VTOL_LAND: ItemKind.LAND,
    M.MAV_CMD_DO_CHANGE_SPEED: ItemKind.CHANGE_SPEED,
    M.MAV_CMD_NAV_LOITER_UNLIM: ItemKind.LOITER_UNLIM,
    M.MAV_CMD_NAV_LOITER_TURNS: ItemKind.LOITER_TURNS,
    M.MAV_CMD_NAV_DELAY: ItemKind.DELAY,
    M.MAV_CMD_DO_JUMP: ItemKind.JUMP,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: ItemKind.RETURN,
    **{cmd: ItemKind.IGNORED for cmd in IGNORED_COMMANDS},
})

#: ItemKind -> the MAV_CMD it is written as (the first command of that kind above).
COMMAND_OF_KIND = MappingProxyType({kind: cmd for cmd, kind in reversed(KIND_OF_COMMAND.items())})

#: MAV_FRAME -> the capability's frame (the _INT frames are the same frames).
FRAME_OF = MappingProxyType({
    M.MAV_FRAME_LOCAL_NED: Frame.LOCAL_NED,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT: Frame.GLOBAL_RELATIVE,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE,
    M.MAV_FRAME_GLOBAL: Frame.GLOBAL_AMSL,
    M.MAV_FRAME_GLOBAL_INT: Frame.GLOBAL_AMSL,
    M.MAV_FRAME_MISSION: Frame.NONE,
})

#: The commands whose x, y, z are the position flown to (their kind is positional in the capability table).
NAV_COMMANDS = frozenset(c for c, kind in KIND_OF_COMMAND.items() if CAPABILITY.spec(kind).positional)

#: Mission type FENCE: polygon vertices (param1 the polygon's vertex count, param2 an inclusion's group).
FENCE_POLYGON_COMMANDS = frozenset({M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION})
#: Mission type FENCE: circles (param1 the radius, m).
FENCE_CIRCLE_COMMANDS = frozenset({M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION})
#: The zones the vehicle must be inside (the others it must stay out of).
FENCE_INCLUSION_COMMANDS = frozenset({M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                      M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION})
#: Every command a fence may hold (the return point too).
FENCE_COMMANDS = FENCE_POLYGON_COMMANDS | FENCE_CIRCLE_COMMANDS | {M.MAV_CMD_NAV_FENCE_RETURN_POINT}
#: Mission type RALLY: a rally point.
RALLY_COMMAND = M.MAV_CMD_NAV_RALLY_POINT


def command_name(command: int) -> str:
    """The MAV_CMD name without its ``MAV_CMD_`` prefix (or ``command N``)."""
    e = M.enums["MAV_CMD"].get(command)
    return e.name.removeprefix("MAV_CMD_") if e is not None else f"command {command}"


def spec_of(command: int) -> ItemSpec | None:
    """The capability of MAV_CMD ``command``, or None when the vehicle does not fly it."""
    kind = KIND_OF_COMMAND.get(command)
    return None if kind is None else CAPABILITY.spec(kind)
