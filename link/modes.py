"""Vehicle modes on the MAVLink side: PX4's custom modes in HEARTBEAT, DO_SET_MODE and SET_MODE.

The adapter presents itself as ``MAV_AUTOPILOT_PX4`` so that MAVSDK decodes
its flight modes, QGroundControl picks its PX4 plugin and MAVProxy/pymavlink
name the modes. PX4 packs a custom mode as ``main << 16 | sub << 24``
(``px4_custom_mode.h``). Each :class:`controller.model.enums.Mode` is shown as
one PX4 mode, and each PX4 mode a ground station may ask for maps onto one
controller request (:func:`request_for`: ``Command.SET_MODE`` with the mode;
what it does on the ground and in the air is the controller's, as PX4's
commander decides it), the same table for DO_SET_MODE and the SET_MODE
message:

===========  ======================  ===========================================
Mode         PX4 custom mode         asked for with that mode
===========  ======================  ===========================================
DISARMED     AUTO.LOITER (4, 3)      (PX4 rests on the ground in Hold)
ARMED        AUTO.LOITER (4, 3)
TAKEOFF      AUTO.TAKEOFF (4, 2)     takeoff to ``MIS_TAKEOFF_ALT``
HOLD         AUTO.LOITER (4, 3)      hold where the reference is (on the ground: chosen, flown once in the air)
MISSION      AUTO.MISSION (4, 4)     the mission from its current item
RTL          AUTO.RTL (4, 5)         return (home or the closest rally point)
LAND         AUTO.LAND (4, 6)        land here
DESCEND      AUTO.LAND (4, 6)        (a failsafe's; PX4 shows nav state DESCEND as AUTO.LAND)
TRACK        AUTO.EXTERNAL1 (4, 11)  refused (started with the simulator's scenario)
POSITION     POSCTL (3, 0)           sticks: velocities, position held
ORBIT        POSCTL.ORBIT (3, 1)     POSCTL (PX4 ignores POSCTL's sub mode: DO_ORBIT)
ALTITUDE     ALTCTL (2, 0)           sticks: climb rate, altitude held
OFFBOARD     OFFBOARD (6, 0)         the setpoints being streamed
FOLLOW       AUTO.FOLLOW_TARGET      follow the target FOLLOW_TARGET streams
             (4, 8)                  (MAVSDK's ``follow_me.start``)
===========  ======================  ===========================================

On the ground the vehicle shows Hold, as PX4 v1.14+ does (commander's
``UserModeIntention`` starts in, and falls back after a disarm to,
``NAVIGATION_STATE_AUTO_LOITER``): MAVSDK reports HOLD, QGroundControl
"Hold", MAVProxy "LOITER". PX4 never shows AUTO.READY (4, 1); asked for, it
is refused as PX4's commander refuses an unknown AUTO sub mode. Whether the
vehicle is flying is EXTENDED_SYS_STATE's landed state, as in PX4.

TRACK flies a built-in reference (the paper's scenario): not a mission and
not offboard, it is shown as PX4's first external mode (v1.15's ROS 2 modes
are ``AUTO.EXTERNAL1`` .. ``8``), so no tool mistakes it for OFFBOARD.

The HEARTBEAT base mode carries the flags PX4 (v1.14 on) derives from its
control-mode flags (``streams/HEARTBEAT.hpp``): custom mode enabled always,
armed when armed; auto, guided and stabilised for the AUTO modes; manual
input and stabilised for POSCTL and ALTCTL; stabilised alone for ORBIT and
OFFBOARD.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from controller.model.enums import Command, Mode
from controller.transport import wire

__all__ = ["MAIN_MANUAL", "MAIN_ALTCTL", "MAIN_POSCTL", "MAIN_AUTO", "MAIN_OFFBOARD", "SUB_READY",
           "SUB_TAKEOFF", "SUB_LOITER", "SUB_MISSION", "SUB_RTL", "SUB_LAND", "SUB_FOLLOW_TARGET", "SUB_EXTERNAL1",
           "SUB_ORBIT",
           "NAMES", "pack", "unpack", "custom_mode", "base_mode", "name", "request_for", "PX4_MODE"]

M = mavlink
MAIN_MANUAL = 1
MAIN_ALTCTL = 2
MAIN_POSCTL = 3
MAIN_AUTO = 4
MAIN_OFFBOARD = 6
SUB_READY = 1
SUB_TAKEOFF = 2
SUB_LOITER = 3
SUB_MISSION = 4
SUB_RTL = 5
SUB_LAND = 6
SUB_FOLLOW_TARGET = 8
SUB_EXTERNAL1 = 11
SUB_ORBIT = 1  # POSCTL's sub mode

#: Each controller mode as the PX4 (main, sub) mode a ground station sees.
PX4_MODE = {
    Mode.DISARMED: (MAIN_AUTO, SUB_LOITER),
    Mode.ARMED: (MAIN_AUTO, SUB_LOITER),
    Mode.TAKEOFF: (MAIN_AUTO, SUB_TAKEOFF),
    Mode.MISSION: (MAIN_AUTO, SUB_MISSION),
    Mode.HOLD: (MAIN_AUTO, SUB_LOITER),
    Mode.LAND: (MAIN_AUTO, SUB_LAND),
    Mode.TRACK: (MAIN_AUTO, SUB_EXTERNAL1),
    Mode.RTL: (MAIN_AUTO, SUB_RTL),
    Mode.ORBIT: (MAIN_POSCTL, SUB_ORBIT),
    Mode.POSITION: (MAIN_POSCTL, 0),
    Mode.ALTITUDE: (MAIN_ALTCTL, 0),
    Mode.OFFBOARD: (MAIN_OFFBOARD, 0),
    Mode.DESCEND: (MAIN_AUTO, SUB_LAND),
    Mode.FOLLOW: (MAIN_AUTO, SUB_FOLLOW_TARGET),
}

#: PX4's names (as QGroundControl and MAVProxy show them).
NAMES = {
    (MAIN_AUTO, SUB_READY): "READY",
    (MAIN_AUTO, SUB_TAKEOFF): "TAKEOFF",
    (MAIN_AUTO, SUB_LOITER): "LOITER",
    (MAIN_AUTO, SUB_MISSION): "MISSION",
    (MAIN_AUTO, SUB_RTL): "RTL",
    (MAIN_AUTO, SUB_LAND): "LAND",
    (MAIN_AUTO, SUB_FOLLOW_TARGET): "FOLLOWME",
    (MAIN_AUTO, SUB_EXTERNAL1): "EXTERNAL1",
    (MAIN_POSCTL, 0): "POSCTL",
    (MAIN_POSCTL, SUB_ORBIT): "ORBIT",
    (MAIN_ALTCTL, 0): "ALTCTL",
    (MAIN_OFFBOARD, 0): "OFFBOARD",
}

def _set(mode: Mode) -> wire.CommandRequest:
    return wire.CommandRequest(Command.SET_MODE, False, float(mode))


#: PX4 (main, sub) -> the controller request that enters it (None: refused, the reason beside it).
_REQUESTS: dict[tuple[int, int], tuple[wire.CommandRequest | None, str]] = {
    (MAIN_AUTO, SUB_TAKEOFF): (_set(Mode.TAKEOFF), ""),
    (MAIN_AUTO, SUB_LOITER): (_set(Mode.HOLD), ""),
    (MAIN_AUTO, SUB_MISSION): (_set(Mode.MISSION), ""),
    (MAIN_AUTO, SUB_RTL): (_set(Mode.RTL), ""),
    (MAIN_AUTO, SUB_LAND): (_set(Mode.LAND), ""),
    (MAIN_POSCTL, 0): (_set(Mode.POSITION), ""),
    (MAIN_ALTCTL, 0): (_set(Mode.ALTITUDE), ""),
    (MAIN_OFFBOARD, 0): (_set(Mode.OFFBOARD), ""),
    (MAIN_AUTO, SUB_FOLLOW_TARGET): (_set(Mode.FOLLOW), ""),
    (MAIN_AUTO, SUB_READY): (None, "unsupported auto mode READY (PX4 has no such state since v1.14)"),
    (MAIN_AUTO, SUB_EXTERNAL1): (None, "EXTERNAL1 (the built-in track) starts with the simulator's scenario"),
}

_AUTO_FLAGS = M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
_STICK_FLAGS = M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
#: (main, sub) -> base mode flags, as PX4 v1.14+ derives them from its control-mode flags.
_FLAGS = {
    MAIN_AUTO: _AUTO_FLAGS,
    MAIN_OFFBOARD: M.MAV_MODE_FLAG_STABILIZE_ENABLED,
    MAIN_POSCTL: _STICK_FLAGS,
    MAIN_ALTCTL: _STICK_FLAGS,
}
_FLAGS_SUB = {(MAIN_POSCTL, SUB_ORBIT): M.MAV_MODE_FLAG_STABILIZE_ENABLED}


def pack(main: int, sub: int) -> int:
    """PX4's custom mode word: ``main << 16 | sub << 24``."""
    return (main & 0xFF) << 16 | (sub & 0xFF) << 24


def unpack(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom mode word."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def custom_mode(mode: Mode) -> int:
    return pack(*PX4_MODE[mode])


def base_mode(mode: Mode, armed: bool) -> int:
    """HEARTBEAT base mode: custom mode enabled, the armed flag, and PX4's flags for the mode shown."""
    flags = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= M.MAV_MODE_FLAG_SAFETY_ARMED
    px4 = PX4_MODE[mode]
    return flags | _FLAGS_SUB.get(px4, _FLAGS.get(px4[0], 0))


def name(mode: Mode) -> str:
    """The PX4 name a ground station shows for ``mode``."""
    return NAMES[PX4_MODE[mode]]


def request_for(main: int, sub: int) -> tuple[wire.CommandRequest | None, str]:
    """The controller request that enters PX4 mode (main, sub), or (None, why it is refused).

    A mode not in the table (MANUAL, ACRO, STABILIZED: no stick-to-attitude
    modes here) is (None, ""): unsupported rather than refused.
    """
    if main != MAIN_AUTO and main != MAIN_POSCTL:
        sub = 0  # PX4 reads the sub mode only for AUTO and POSCTL
    return _REQUESTS.get((main, sub), (None, ""))
