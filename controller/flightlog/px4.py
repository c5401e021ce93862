"""PX4's numbers the flight log speaks in: navigation and arming states, logging modes.

``vehicle_status.nav_state`` is what Flight Review shades its plots by, so
each mode is logged as the PX4 v1.15 navigation state PX4 would be in
(``msg/VehicleStatus.msg``, ``NAVIGATION_STATE_*``): the PX4 mode it is
shown as on the MAVLink side (:mod:`link.modes`), the idle modes as
``AUTO_LOITER`` (PX4 rests in Hold), TRACK as ``EXTERNAL1``. DESCEND is
PX4's own ``DESCEND`` (12), which HEARTBEAT shows as AUTO.LAND: the log
tells the two apart as PX4's does; FOLLOW is ``AUTO_FOLLOW_TARGET`` (19).
"""

from __future__ import annotations

from controller.model.enums import Mode

__all__ = ["NAV_STATE", "NAV_STATE_NAMES", "ARMING_STATE_DISARMED", "ARMING_STATE_ARMED", "VEHICLE_TYPE_ROTARY_WING",
           "SdlogMode", "nav_state"]

#: PX4's vehicle_status.nav_state numbers, with PX4's names (NAVIGATION_STATE_<name>).
NAV_STATE_NAMES = {0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO_MISSION", 4: "AUTO_LOITER", 5: "AUTO_RTL",
                   10: "ACRO", 12: "DESCEND", 13: "TERMINATION", 14: "OFFBOARD", 15: "STAB", 17: "AUTO_TAKEOFF",
                   18: "AUTO_LAND", 19: "AUTO_FOLLOW_TARGET", 20: "AUTO_PRECLAND", 21: "ORBIT",
                   22: "AUTO_VTOL_TAKEOFF", **{23 + i: f"EXTERNAL{i + 1}" for i in range(8)}}
_BY_NAME = {v: k for k, v in NAV_STATE_NAMES.items()}

#: Each controller mode as the navigation state PX4 would be in.
NAV_STATE = {
    Mode.DISARMED: _BY_NAME["AUTO_LOITER"],
    Mode.ARMED: _BY_NAME["AUTO_LOITER"],
    Mode.TAKEOFF: _BY_NAME["AUTO_TAKEOFF"],
    Mode.MISSION: _BY_NAME["AUTO_MISSION"],
    Mode.HOLD: _BY_NAME["AUTO_LOITER"],
    Mode.LAND: _BY_NAME["AUTO_LAND"],
    Mode.TRACK: _BY_NAME["EXTERNAL1"],
    Mode.RTL: _BY_NAME["AUTO_RTL"],
    Mode.ORBIT: _BY_NAME["ORBIT"],
    Mode.POSITION: _BY_NAME["POSCTL"],
    Mode.ALTITUDE: _BY_NAME["ALTCTL"],
    Mode.OFFBOARD: _BY_NAME["OFFBOARD"],
    Mode.DESCEND: _BY_NAME["DESCEND"],
    Mode.FOLLOW: _BY_NAME["AUTO_FOLLOW_TARGET"],
}

ARMING_STATE_DISARMED = 1  # vehicle_status.arming_state (v1.15)
ARMING_STATE_ARMED = 2
VEHICLE_TYPE_ROTARY_WING = 1  # vehicle_status.vehicle_type


def nav_state(mode: Mode) -> int:
    """The navigation state PX4 logs for ``mode``."""
    return NAV_STATE[Mode(mode)]


class SdlogMode:
    """``SDLOG_MODE``: when PX4's logger writes (``logger.cpp``; the setting of
    :class:`controller.autopilot.settings.FlightSettings`)."""

    DISABLED = -1
    WHILE_ARMED = 0  # from arming to disarming, a file per armed flight (the default)
    BOOT_UNTIL_DISARM = 1  # from boot to the first disarm, then as WHILE_ARMED
    BOOT_UNTIL_SHUTDOWN = 2
    AUX1 = 3  # on PX4 an RC switch; here no RC: as WHILE_ARMED
    FIRST_ARM_UNTIL_SHUTDOWN = 4
