"""Failure injection on the simulated sensors and motors: PX4's ``MAV_CMD_INJECT_FAILURE`` as PX4 SITL applies it.

A request names a failure unit, a failure type and an instance (MAVLink's
``FAILURE_UNIT`` and ``FAILURE_TYPE`` numbers, instance 0 for all, 1 for the
first). What PX4 v1.15's simulation injectors support is supported here, the
same way (``src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp``
``check_failure_injections``, the GPS injector of PX4's simulated receivers,
``src/modules/control_allocator/FailureInjector.cpp`` for the motors):

==========  ===========================  ==========================================================
unit        types                        effect
==========  ===========================  ==========================================================
GPS         ok, off, stuck, wrong        off: no sample; stuck: the last sample again (its time of
                                         validity kept); wrong: +1 deg latitude and longitude (as
                                         metres north and east of home, its height kept)
barometer   ok, off, stuck               off: no sample; stuck: the pressure and temperature frozen
mag         ok, off, stuck               off: no sample; stuck: the field frozen
accel       ok, off, stuck               off: no IMU sample at all (PX4's vehicle_imu needs both);
                                         stuck: the specific force frozen
gyro        ok, off, stuck               off: as accel off; stuck: the rate frozen
motor       ok, off                      the rotor (1 .. 4 of PX4's quad X, 0 all) gives no thrust
==========  ===========================  ==========================================================

Anything else (garbage, slow, delayed, intermittent; the other units; motor
stuck and wrong, which PX4 applies to ESC telemetry this simulator has none
of; a second instance of a sensor there is one of) is MAV_RESULT_UNSUPPORTED,
nothing changed. *ok* ends the unit's failures. The simulator serves
``SYS_FAILURE_EN`` (PX4's default 0): while it is 0 every request is
MAV_RESULT_DENIED (PX4's MAVLink receiver answers so).

A failure takes effect at the start of the next plant step the lockstep
integrates (:meth:`Failures.apply` queues, :meth:`Failures.take_effect`
applies, in the lockstep's thread), so on the stepped clock a failure
requested at a given step gives the same flight every run.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from controller.model import measurements as M
from controller.model.enums import Result
from controller.params import param

__all__ = ["FailureSettings", "Failures", "UNITS", "TYPES", "OK", "OFF", "STUCK", "WRONG", "GPS_WRONG_DEG",
           "FL_SIZE"]

# MAVLink FAILURE_UNIT and FAILURE_TYPE (common.xml)
GYRO, ACCEL, MAG, BARO, GPS = 0, 1, 2, 3, 4
MOTOR = 101
UNITS = {GYRO: "gyro", ACCEL: "accel", MAG: "mag", BARO: "baro", GPS: "GPS", 5: "optical flow", 6: "VIO",
         7: "distance sensor", 8: "airspeed", 100: "battery", MOTOR: "motor", 102: "servo", 103: "avoidance",
         104: "RC signal", 105: "MAVLink signal"}
OK, OFF, STUCK, GARBAGE, WRONG, SLOW, DELAYED, INTERMITTENT = range(8)
TYPES = {OK: "ok", OFF: "off", STUCK: "stuck", GARBAGE: "garbage", WRONG: "wrong", SLOW: "slow", DELAYED: "delayed",
         INTERMITTENT: "intermittent"}
#: What each unit supports (module docstring).
SUPPORTED = {GPS: (OK, OFF, STUCK, WRONG), BARO: (OK, OFF, STUCK), MAG: (OK, OFF, STUCK), ACCEL: (OK, OFF, STUCK),
             GYRO: (OK, OFF, STUCK), MOTOR: (OK, OFF)}
GPS_WRONG_DEG = 1.0  # deg added to latitude and longitude (PX4's GPS injector)
N_MOTORS = 4

# the array the world's kernel reads: each sensor's mode, then what a stuck one repeats
FL_GYRO, FL_ACCEL, FL_MAG, FL_BARO, FL_GPS = 0, 1, 2, 3, 4
FL_GPS_OFFSET = 5  # (3) m, NED
FL_GYRO_HELD = 8  # (3)
FL_ACCEL_HELD = 11  # (3)
FL_MAG_HELD = 14  # (3)
FL_BARO_HELD = 17  # (2) pressure, temperature
FL_GPS_HELD = 19  # (GPS_SIZE)
FL_SIZE = FL_GPS_HELD + M.GPS_SIZE
_SLOT = {GYRO: FL_GYRO, ACCEL: FL_ACCEL, MAG: FL_MAG, BARO: FL_BARO, GPS: FL_GPS}
_WGS84_A, _WGS84_E2 = 6378137.0, 6.69437999014e-3


@dataclass(frozen=True)
class FailureSettings:
    """The simulator's failure-injection switch (PX4's parameter)."""

    enabled: float = param(0.0, "SYS_FAILURE_EN", 0.0, 1.0, "", "failure injection: 0 refused, 1 allowed",
                          integer=True)


def wrong_offset_ned(lat_deg: float) -> np.ndarray:
    """The NED offset (m) of ``+GPS_WRONG_DEG`` in latitude and longitude at ``lat_deg`` (WGS-84 radii of
    curvature there; no change in height, as PX4's injector keeps the altitude)."""
    lat = math.radians(lat_deg)
    s2 = math.sin(lat) ** 2
    r_n = _WGS84_A * (1.0 - _WGS84_E2) / (1.0 - _WGS84_E2 * s2) ** 1.5  # meridian
    r_e = _WGS84_A / math.sqrt(1.0 - _WGS84_E2 * s2)  # prime vertical
    d = math.radians(GPS_WRONG_DEG)
    return np.array([d * r_n, d * r_e * math.cos(lat), 0.0])


class Failures:
    """The failures in force on one simulated vehicle (module docstring).

    Parameters
    ----------
    plant : sitl.physics.plant.Plant
        The rotors' owner (:attr:`~sitl.physics.plant.Plant.motors_off`).
    sensors : sitl.sensors.suite.SensorConfig, optional
        The sensors simulated (None: none, only motor failures apply).
    meas : ndarray, optional
        The world's measurement block (what a stuck sensor repeats is read from it).
    """

    def __init__(self, plant, sensors=None, meas: np.ndarray | None = None) -> None:
        self.plant = plant
        self.sensors = sensors
        self.meas = meas
        self.array = np.zeros(FL_SIZE)
        self.settings = FailureSettings()
        self._lock = threading.Lock()
        self._pending: list[tuple[int, int, int]] = []
        if sensors is not None:
            self.array[FL_GPS_OFFSET:FL_GPS_OFFSET + 3] = wrong_offset_ned(sensors.home_lat)

    def _has(self, unit: int) -> bool:
        if unit == MOTOR:
            return True
        s = self.sensors
        if s is None:
            return False
        return {GPS: s.gps, BARO: s.baro, MAG: s.mag, ACCEL: s.imu, GYRO: s.imu}[unit] is not None

    def check(self, unit: int, kind: int, instance: int) -> tuple[Result, str]:
        """Whether a request can be taken, and the words to say (the request is not applied)."""
        what = UNITS.get(unit, f"unit {unit}")
        how = TYPES.get(kind, f"type {kind}")
        if not self.settings.enabled:
            return Result.DENIED, "failure injection disabled (SYS_FAILURE_EN 0)"
        if unit not in SUPPORTED:
            return Result.UNSUPPORTED, f"failure injection: {what} is not simulated"
        if kind not in SUPPORTED[unit]:
            return Result.UNSUPPORTED, f"failure injection: {what} {how} is not supported"
        count = N_MOTORS if unit == MOTOR else 1
        if not 0 <= instance <= count:
            return Result.UNSUPPORTED, f"failure injection: there is no {what} {instance}"
        if not self._has(unit):
            return Result.UNSUPPORTED, f"failure injection: no {what} is simulated (start with --sensors)"
        return self.describe(unit, kind, instance)

    @staticmethod
    def describe(unit: int, kind: int, instance: int) -> tuple[Result, str]:
        """The words for an accepted failure: ``"failure: GPS off"``, ``"failure: motor 2 off"``."""
        what = UNITS.get(unit, f"unit {unit}")
        name = f"motor {instance}" if unit == MOTOR and instance else ("motors" if unit == MOTOR else what)
        return Result.ACCEPTED, f"failure: {name} {TYPES.get(kind, f'type {kind}')}"

    def apply(self, unit: int, kind: int, instance: int) -> tuple[Result, str]:
        """Check a request and, accepted, queue it for the next plant step (:meth:`take_effect`)."""
        result, text = self.check(int(unit), int(kind), int(instance))
        if result == Result.ACCEPTED:
            with self._lock:
                self._pending.append((int(unit), int(kind), int(instance)))
        return result, text

    @property
    def pending(self) -> bool:
        return bool(self._pending)

    def take_effect(self) -> list[tuple[int, int, int]]:
        """Apply the queued requests now (the lockstep's thread, before a plant step); returns them."""
        with self._lock:
            todo, self._pending = self._pending, []
        for unit, kind, instance in todo:
            self._set(unit, kind, instance)
        return todo

    def _set(self, unit: int, kind: int, instance: int) -> None:
        a = self.array
        if unit == MOTOR:
            bits = (1 << N_MOTORS) - 1 if instance == 0 else 1 << (instance - 1)
            mask = self.plant.motors_off
            self.plant.motors_off = mask | bits if kind == OFF else mask & ~bits
            return
        a[_SLOT[unit]] = kind
        if kind != STUCK or self.meas is None:
            return
        m = self.meas
        if unit in (ACCEL, GYRO):
            n = int(m[M.M_N_IMU])
            row = M.M_IMU + max(n - 1, 0) * M.IMU_STRIDE
            src, dst = (row + 4, FL_ACCEL_HELD) if unit == ACCEL else (row + 1, FL_GYRO_HELD)
            a[dst:dst + 3] = m[src:src + 3]
        elif unit == MAG:
            a[FL_MAG_HELD:FL_MAG_HELD + 3] = m[M.M_MAG + 1:M.M_MAG + 4]
        elif unit == BARO:
            a[FL_BARO_HELD:FL_BARO_HELD + 2] = m[M.M_BARO + 1:M.M_BARO + 3]
        elif unit == GPS:
            a[FL_GPS_HELD:FL_GPS_HELD + M.GPS_SIZE] = m[M.M_GPS:M.M_GPS + M.GPS_SIZE]

    def mode(self, unit: int) -> int:
        """The failure type in force on a sensor unit (0: none)."""
        return int(self.array[_SLOT[unit]])
