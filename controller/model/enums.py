"""The vocabulary the processes share: vehicle modes, commands, results, mission item kinds, severities.

Plain integer enums: their numbers travel in the wire schema
(:mod:`controller.transport.wire`), which imports them; the autopilot and
the simulator use them by name. MAVLink numbers are the link's business
(:mod:`link.modes`, :mod:`link.mission`).
"""

from __future__ import annotations

import enum

__all__ = ["Mode", "Command", "Result", "ItemKind", "Severity", "SimState", "StatusFlag"]


class Mode(enum.IntEnum):
    """The vehicle modes held by the controller process."""

    DISARMED = 0
    ARMED = 1  # armed, idle on the ground
    TAKEOFF = 2
    MISSION = 3
    HOLD = 4
    LAND = 5
    TRACK = 6  # flying a built-in reference (the paper scenario)
    RTL = 7  # return to home or the closest rally point, land
    ORBIT = 8  # circle a point
    POSITION = 9  # manual velocity sticks, position held when centred (PX4 POSCTL)
    ALTITUDE = 10  # manual sticks, altitude held when centred (PX4 ALTCTL)
    OFFBOARD = 11  # setpoints streamed from the ground (PX4 OFFBOARD)
    DESCEND = 12  # straight down without a horizontal position (PX4 nav state DESCEND): a failsafe's
    FOLLOW = 13  # follow a target the ground streams (PX4 AUTO.FOLLOW_TARGET)


class Command(enum.IntEnum):
    """Vehicle commands sent to the controller (MAVLink commands map onto these).

    Parameters ``p1`` .. ``p7`` in SI units, positions in NED about home; NaN means
    "unset": the vehicle's default or the value in force (PX4's convention).
    """

    ARM = 1
    DISARM = 2
    TAKEOFF = 3  # p1: altitude above home, m
    LAND = 4
    HOLD = 5
    MISSION_START = 6  # p1: first item index
    SET_MISSION_CURRENT = 7  # p1: item index
    RETURN = 8
    REPOSITION = 9  # p1 ground speed m/s (<= 0: default), p2 yaw rad, p3 p4 p5 north east down m, p6 1: switch to HOLD
    ORBIT = 10  # p1 radius m (> 0 clockwise), p2 speed m/s, p3 yaw behaviour, p4 p5 centre north east m, p6 down m
    SET_MODE = 11  # p1: a Mode number


class Result(enum.IntEnum):
    """Outcome of a request (command, mission upload, parameter)."""

    ACCEPTED = 0
    DENIED = 1  # valid, but not now (e.g. arming in the air)
    FAILED = 2
    UNSUPPORTED = 3
    INVALID = 4  # a bad value
    UNKNOWN = 5  # no such parameter / item
    NO_SPACE = 6  # too many items
    TEMPORARILY_REJECTED = 7  # a mode that cannot start now (PX4's commander answers so)


class ItemKind(enum.IntEnum):
    """Mission item kinds the controller flies (MAV_CMD_NAV_* / DO_CHANGE_SPEED)."""

    TAKEOFF = 1
    WAYPOINT = 2
    SPLINE_WAYPOINT = 3
    LOITER_TIME = 4  # param: hold time, s
    LAND = 5
    CHANGE_SPEED = 6  # param: speed, m/s
    LOITER_UNLIM = 7  # fly there and hold until told otherwise
    LOITER_TURNS = 8  # param: turns; param2: radius, m (> 0 clockwise seen from above)
    DELAY = 9  # param: hold time where the vehicle is, s
    JUMP = 10  # param: repeats; param2: the seq of the item to jump to
    RETURN = 11  # return to launch (or the closest rally point) and land
    IGNORED = 12  # a payload item the vehicle has no payload for (camera, gimbal, ROI): flown past


class Severity(enum.IntEnum):
    """As MAV_SEVERITY."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


class SimState(enum.IntEnum):
    RUNNING = 0
    WAITING_CONTROLLER = 1  # no controller, or a reply is late: the plant is held
    FINISHED = 2
    PAUSED = 3  # the clock stands still at a step (clock control: a test runs it with run_for)


class StatusFlag(enum.IntFlag):
    """What the controller's status says beyond its mode (for SYS_STATUS and the failsafe reports)."""

    FENCE_ENABLED = 1  # a fence zone or a distance limit is in force
    FENCE_BREACHED = 2
    DATA_LINK_LOST = 4  # no ground-station heartbeat for COM_DL_LOSS_T
    BATTERY_LOW = 8  # at or below BAT_LOW_THR
    BATTERY_CRITICAL = 16  # at or below BAT_CRIT_THR
    FAILSAFE = 32  # a failsafe action is being flown (PX4's vehicle_status.failsafe)
    POSITION_INVALID = 64  # the local position cannot carry the position modes (controller.autopilot.failsafe)
    GLOBAL_POSITION_INVALID = 128
    ALTITUDE_INVALID = 256
    ATTITUDE_INVALID = 512
    LANDED = 1024  # the land detector says landed (PX4's vehicle_land_detected.landed)
