"""The vocabulary the processes share: vehicle modes, commands, results, mission item kinds, severities.

Plain integer enums: their numbers travel in the wire schema
(:mod:`controller.transport.wire`), which imports them; the autopilot and
the simulator use them by name. MAVLink numbers are the link's business
(:mod:`link.modes`, :mod:`link.mission`).
"""

from __future__ import annotations

import enum

__all__ = ["Mode", "Command", "Result", "ItemKind", "Severity", "SimState"]


class Mode(enum.IntEnum):
    """The vehicle modes held by the controller process."""

    DISARMED = 0
    ARMED = 1  # armed, idle on the ground
    TAKEOFF = 2
    MISSION = 3
    HOLD = 4
    LAND = 5
    TRACK = 6  # flying a built-in reference (the paper scenario)


class Command(enum.IntEnum):
    """Vehicle commands sent to the controller (MAVLink commands map onto these)."""

    ARM = 1
    DISARM = 2
    TAKEOFF = 3  # p1: altitude above home, m
    LAND = 4
    HOLD = 5
    MISSION_START = 6  # p1: first item index
    SET_MISSION_CURRENT = 7  # p1: item index


class Result(enum.IntEnum):
    """Outcome of a request (command, mission upload, parameter)."""

    ACCEPTED = 0
    DENIED = 1  # valid, but not now (e.g. arming in the air)
    FAILED = 2
    UNSUPPORTED = 3
    INVALID = 4  # a bad value
    UNKNOWN = 5  # no such parameter / item
    NO_SPACE = 6  # too many items


class ItemKind(enum.IntEnum):
    """Mission item kinds the controller flies (MAV_CMD_NAV_* / DO_CHANGE_SPEED)."""

    TAKEOFF = 1
    WAYPOINT = 2
    SPLINE_WAYPOINT = 3
    LOITER_TIME = 4  # param: hold time, s
    LAND = 5
    CHANGE_SPEED = 6  # param: speed, m/s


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

