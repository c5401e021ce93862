"""The vehicle's flight settings: the ``AP_*`` parameters a ground station sees (all REAL32 over MAVLink)."""

from __future__ import annotations

from dataclasses import dataclass

from controller.params import gain

__all__ = ["FlightSettings"]


@dataclass(frozen=True)
class FlightSettings:
    """Vehicle settings the ground station sees as parameters (all REAL32 over MAVLink)."""

    takeoff_alt: float = gain(5.0, "AP_TKO_ALT", 0.5, 300.0, "m", "takeoff altitude when none is given")  # m
    cruise_speed: float = gain(2.0, "AP_CRUISE", 0.1, 15.0, "m/s", "mission speed until CHANGE_SPEED")  # m/s
    climb_speed: float = gain(1.0, "AP_CLIMB", 0.1, 5.0, "m/s", "peak vertical speed of a takeoff")  # m/s
    land_speed: float = gain(0.6, "AP_LAND_SPD", 0.2, 1.5, "m/s", "descent speed when landing")  # m/s
    acc_max: float = gain(2.5, "AP_ACC_MAX", 0.2, 6.0, "m/s^2", "peak planned acceleration")  # m/s^2
    yaw_rate_max: float = gain(0.8, "AP_YAW_RATE", 0.1, 3.0, "rad/s", "peak planned yaw rate")  # rad/s
    touchdown_s: float = gain(0.3, "AP_TD_CONFIRM", 0.02, 5.0, "s", "on the ground this long: touchdown")  # s
    disarm_delay: float = gain(2.0, "AP_DISARM_S", 0.0, 600.0, "s", "disarm after touchdown, 0 never")  # s
