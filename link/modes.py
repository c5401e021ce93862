"""Vehicle modes on the MAVLink side: PX4-style custom modes in HEARTBEAT and DO_SET_MODE.

The adapter presents itself as ``MAV_AUTOPILOT_PX4`` so that MAVSDK decodes
its flight modes and starts missions the way it does on PX4 (DO_SET_MODE
with custom main mode 4 AUTO, sub mode 4 MISSION), QGroundControl picks its
PX4 plugin, and MAVProxy/pymavlink name the modes. PX4 packs a custom mode
as ``main << 16 | sub << 24``. Each :class:`controller.model.enums.Mode` maps to one
(custom mode, armed flag) pair:

===========  ==================  =====
Mode    PX4 custom mode      armed
===========  ==================  =====
DISARMED     AUTO.READY (4, 1)    no
ARMED        AUTO.READY (4, 1)    yes   (armed, idle on the ground)
TAKEOFF      AUTO.TAKEOFF (4, 2)  yes
MISSION      AUTO.MISSION (4, 4)  yes
HOLD         AUTO.LOITER (4, 3)   yes
LAND         AUTO.LAND (4, 6)     yes
TRACK        OFFBOARD (6, 0)      yes   (a built-in reference, not a mission)
===========  ==================  =====
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from controller.model.enums import Mode

__all__ = ["MAIN_AUTO", "MAIN_OFFBOARD", "SUB_READY", "SUB_TAKEOFF", "SUB_LOITER", "SUB_MISSION", "SUB_RTL",
           "SUB_LAND", "NAMES", "pack", "unpack", "custom_mode", "base_mode", "name"]

MAIN_AUTO = 4
MAIN_OFFBOARD = 6
SUB_READY = 1
SUB_TAKEOFF = 2
SUB_LOITER = 3
SUB_MISSION = 4
SUB_RTL = 5
SUB_LAND = 6

_MODE = {
    Mode.DISARMED: (MAIN_AUTO, SUB_READY),
    Mode.ARMED: (MAIN_AUTO, SUB_READY),
    Mode.TAKEOFF: (MAIN_AUTO, SUB_TAKEOFF),
    Mode.MISSION: (MAIN_AUTO, SUB_MISSION),
    Mode.HOLD: (MAIN_AUTO, SUB_LOITER),
    Mode.LAND: (MAIN_AUTO, SUB_LAND),
    Mode.TRACK: (MAIN_OFFBOARD, 0),
}

NAMES = {
    (MAIN_AUTO, SUB_READY): "READY",
    (MAIN_AUTO, SUB_TAKEOFF): "TAKEOFF",
    (MAIN_AUTO, SUB_LOITER): "LOITER",
    (MAIN_AUTO, SUB_MISSION): "MISSION",
    (MAIN_AUTO, SUB_RTL): "RTL",
    (MAIN_AUTO, SUB_LAND): "LAND",
    (MAIN_OFFBOARD, 0): "OFFBOARD",
}


def pack(main: int, sub: int) -> int:
    return (main & 0xFF) << 16 | (sub & 0xFF) << 24


def unpack(custom_mode: int) -> tuple[int, int]:
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def custom_mode(mode: Mode) -> int:
    return pack(*_MODE[mode])


def base_mode(mode: Mode, armed: bool) -> int:
    """HEARTBEAT base mode: custom mode enabled, the armed flag, and the auto/guided flags in auto modes."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if mode != Mode.DISARMED:
        flags |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    return flags


def name(mode: Mode) -> str:
    """The PX4 name a ground station shows for ``mode``."""
    return NAMES[_MODE[mode]]
