"""The sensor and estimator streams: what the simulated sensors read and what the estimator believes.

With a simulator that has sensors (``python -m sitl --sensors``) the state
carries the period's samples (``SensedStateMsg``); with a controller on the
EKF the estimator reports on ``Keys.estimate`` (``EstimatorStatusMsg``).
From them, as PX4 sends them:

- HIGHRES_IMU and SCALED_IMU: the latest IMU sample, magnetometer and
  barometer readings (SI units; SCALED_IMU in mG, mrad/s, mgauss);
- SCALED_PRESSURE: the barometer (hPa, cdegC);
- GPS_RAW_INT from the simulated receiver: its fix type, position (the
  adapter's home turns NED into latitude and longitude), velocity, course,
  satellites, hdop/vdop (``eph``/``epv`` fields) and accuracies (``h_acc``,
  ``v_acc``, mm) -- :meth:`SensorMessages.gps_raw_int` returns None without
  a receiver, and the plain state's GPS_RAW_INT is sent;
- SYS_STATUS sensor bits true to the simulated sensors
  (:meth:`SensorMessages.sensor_bits`): present as simulated, healthy while
  their samples come (the GPS with a 3D fix, the AHRS while the estimator
  fuses);
- ESTIMATOR_STATUS with PX4's ESTIMATOR_STATUS_FLAGS and test ratios;
- WIND_COV: the wind read back from the ESO (horizontal; vertical 0).

ESTIMATOR_STATUS and WIND_COV are sent only while there is an estimate;
the sensor streams only while the state carries samples.
"""

from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from controller.model import measurements as Ms
from link.context import LinkContext

__all__ = ["SENSOR_STREAMS", "SensorMessages", "NOAID_TIMEOUT_S"]

M = mavlink
NOAID_TIMEOUT_S = 5.0  # s without GPS fusion before the horizontal solution is not trusted (PX4 EKF2_NOAID_TOUT)
_FUSED_S = 1.0  # s since a sensor was fused for it to count as fusing

#: name -> (message id, default rate Hz, MAV_DATA_STREAM group): link.streams.messages makes them StreamSpecs.
SENSOR_STREAMS: dict[str, tuple[int, float, int]] = {
    "HIGHRES_IMU": (M.MAVLINK_MSG_ID_HIGHRES_IMU, 10.0, M.MAV_DATA_STREAM_RAW_SENSORS),
    "SCALED_IMU": (M.MAVLINK_MSG_ID_SCALED_IMU, 10.0, M.MAV_DATA_STREAM_RAW_SENSORS),
    "SCALED_PRESSURE": (M.MAVLINK_MSG_ID_SCALED_PRESSURE, 4.0, M.MAV_DATA_STREAM_RAW_SENSORS),
    "ESTIMATOR_STATUS": (M.MAVLINK_MSG_ID_ESTIMATOR_STATUS, 1.0, M.MAV_DATA_STREAM_EXTENDED_STATUS),
    "WIND_COV": (M.MAVLINK_MSG_ID_WIND_COV, 1.0, M.MAV_DATA_STREAM_EXTRA3),
}

_GYRO, _ACCEL, _MAG = M.MAV_SYS_STATUS_SENSOR_3D_GYRO, M.MAV_SYS_STATUS_SENSOR_3D_ACCEL, M.MAV_SYS_STATUS_SENSOR_3D_MAG
_BARO, _GPS, _AHRS = M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE, M.MAV_SYS_STATUS_SENSOR_GPS, M.MAV_SYS_STATUS_AHRS
_HIGHRES_FIELDS = 0x1FFF  # acc, gyro, mag (3 each), abs pressure, diff pressure, pressure alt, temperature


def _i(v: float, lo: int, hi: int) -> int:
    return int(min(max(round(v), lo), hi)) if math.isfinite(v) else 0


class SensorMessages:
    """The builders of :data:`SENSOR_STREAMS`, and what the plain streams ask of the sensors."""

    def __init__(self, ctx: LinkContext) -> None:
        self.mav = ctx.mav
        self.cfg = ctx.cfg
        self.view = ctx.view
        self.builders: dict[str, Callable[[], list]] = {
            "HIGHRES_IMU": self.highres_imu, "SCALED_IMU": self.scaled_imu, "SCALED_PRESSURE": self.scaled_pressure,
            "ESTIMATOR_STATUS": self.estimator_status, "WIND_COV": self.wind_cov,
        }

    # ---- the samples ----------------------------------------------------------------------------
    def _samples(self):
        """``(meas, flags)`` of the latest state, or ``(None, 0)`` without sensors."""
        m = self.view.meas
        if m is None:
            return None, 0
        return m, int(m[Ms.M_FLAGS])

    def _imu(self):
        """``(meas, accel, gyro)`` of the latest IMU sample, or None."""
        m, flags = self._samples()
        if m is None or not flags & Ms.PRESENT_IMU or int(m[Ms.M_N_IMU]) == 0:
            return None
        o = Ms.M_IMU + (int(m[Ms.M_N_IMU]) - 1) * Ms.IMU_STRIDE
        return m, [float(a) for a in m[o + 4:o + 7]], [float(a) for a in m[o + 1:o + 4]]

    def highres_imu(self) -> list:
        imu = self._imu()
        if imu is None:
            return []
        m, acc, gyro = imu
        mag = [float(a) for a in m[Ms.M_MAG + 1:Ms.M_MAG + 4]]
        p = float(m[Ms.M_BARO + Ms.B_PRESSURE])
        alt = _pressure_altitude(p) if p > 0 else 0.0
        return [self.mav.highres_imu_encode(self.view.time_usec(), *acc, *gyro, *mag, p / 100.0, 0.0, alt,
                                            float(m[Ms.M_BARO + Ms.B_TEMPERATURE]), _HIGHRES_FIELDS)]

    def scaled_imu(self) -> list:
        imu = self._imu()
        if imu is None:
            return []
        m, acc, gyro = imu
        g0 = 9.80665
        i16 = (-32768, 32767)
        mag = m[Ms.M_MAG + 1:Ms.M_MAG + 4]
        return [self.mav.scaled_imu_encode(
            self.view.time_boot_ms(), *(_i(a / g0 * 1000.0, *i16) for a in acc), *(_i(w * 1000.0, *i16) for w in gyro),
            *(_i(b * 1000.0, *i16) for b in mag), _i(float(m[Ms.M_BARO + Ms.B_TEMPERATURE]) * 100.0, *i16))]

    def scaled_pressure(self) -> list:
        m, flags = self._samples()
        if m is None or not flags & Ms.PRESENT_BARO:
            return []
        return [self.mav.scaled_pressure_encode(
            self.view.time_boot_ms(), float(m[Ms.M_BARO + Ms.B_PRESSURE]) / 100.0, 0.0,
            _i(float(m[Ms.M_BARO + Ms.B_TEMPERATURE]) * 100.0, -32768, 32767))]

    def gps_raw_int(self) -> list | None:
        """GPS_RAW_INT from the simulated receiver's latest sample; None when the simulator has no receiver."""
        m, flags = self._samples()
        if m is None or not flags & Ms.PRESENT_GPS:
            return None
        g = Ms.M_GPS
        fix = int(m[g + Ms.G_FIX])
        t_us = _i(m[g + Ms.G_T] * 1e6, 0, 2**63 - 1)
        if fix < Ms.GPS_FIX_2D:
            return [self.mav.gps_raw_int_encode(t_us, M.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 0xFFFF, 0xFFFF, 0xFFFF,
                                                0xFFFF, int(m[g + Ms.G_SATS]))]
        n, e, d = (float(a) for a in m[g + 1:g + 4])
        lat, lon, alt = self.cfg.home.to_geodetic(n, e, d)
        vn, ve = float(m[g + 4]), float(m[g + 5])
        gs = math.hypot(vn, ve)
        cog = math.degrees(math.atan2(ve, vn)) % 360.0 if gs > 0.2 else 0.0
        return [self.mav.gps_raw_int_encode(
            t_us, fix, _i(lat * 1e7, -900000000, 900000000), _i(lon * 1e7, -1800000000, 1800000000),
            _i(alt * 1000.0, -2**31, 2**31 - 1), _i(m[g + Ms.G_HDOP] * 100.0, 0, 0xFFFE),
            _i(m[g + Ms.G_VDOP] * 100.0, 0, 0xFFFE), _i(gs * 100.0, 0, 0xFFFE), _i(cog * 100.0, 0, 35999),
            int(m[g + Ms.G_SATS]), 0, _i(m[g + Ms.G_EPH] * 1000.0, 0, 2**32 - 1),
            _i(m[g + Ms.G_EPV] * 1000.0, 0, 2**32 - 1))]

    def sensor_bits(self) -> tuple[int, int] | None:
        """``(present, healthy)`` SYS_STATUS bits of the simulated sensors; None when the state carries none."""
        m, flags = self._samples()
        if m is None:
            return None
        v = self.view
        fresh = v.sim_alive and v.state_fresh()
        present = 0
        healthy = 0
        for have, bits, ok in (
            (Ms.PRESENT_IMU, _GYRO | _ACCEL, int(m[Ms.M_N_IMU]) > 0),
            (Ms.PRESENT_MAG, _MAG, True),
            (Ms.PRESENT_BARO, _BARO, m[Ms.M_BARO + Ms.B_PRESSURE] > 0),
            (Ms.PRESENT_GPS, _GPS, int(m[Ms.M_GPS + Ms.G_FIX]) >= Ms.GPS_FIX_3D),
        ):
            if flags & have:
                present |= bits
                if fresh and ok:
                    healthy |= bits
        present |= _AHRS
        est = v.estimate if v.estimate_fresh() else None
        if fresh and (est is None or est.since_mag < _FUSED_S):  # the truth, or an estimator that fuses
            healthy |= _AHRS
        return present, healthy

    # ---- the estimator -----------------------------------------------------------------------------
    def estimator_flags(self) -> int:
        """PX4's ESTIMATOR_STATUS_FLAGS of the latest estimate."""
        e = self.view.estimate
        flags = M.ESTIMATOR_ATTITUDE
        aided = e.since_gps < NOAID_TIMEOUT_S
        if aided:
            flags |= (M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_POS_HORIZ_REL | M.ESTIMATOR_POS_HORIZ_ABS
                      | M.ESTIMATOR_PRED_POS_HORIZ_REL | M.ESTIMATOR_PRED_POS_HORIZ_ABS)
        else:
            flags |= M.ESTIMATOR_CONST_POS_MODE
        if aided or e.since_baro < _FUSED_S:
            flags |= M.ESTIMATOR_VELOCITY_VERT
        if e.since_baro < _FUSED_S or e.since_gps < _FUSED_S:
            flags |= M.ESTIMATOR_POS_VERT_ABS
        if e.gps_glitch:
            flags |= M.ESTIMATOR_GPS_GLITCH
        return flags

    def estimator_status(self) -> list:
        v = self.view
        if not v.estimate_fresh():
            return []
        e = v.estimate
        return [self.mav.estimator_status_encode(
            _i(e.t * 1e6, 0, 2**63 - 1), self.estimator_flags(), e.vel_ratio, e.pos_horiz_ratio, e.pos_vert_ratio,
            e.mag_ratio, 0.0, 0.0, float(math.hypot(e.pos_sd[0], e.pos_sd[1])), float(e.pos_sd[2]))]

    def wind_cov(self) -> list:
        v = self.view
        if not v.estimate_fresh():
            return []
        e = v.estimate
        _, _, alt = v.geodetic()
        return [self.mav.wind_cov_encode(
            _i(e.t * 1e6, 0, 2**63 - 1), float(e.wind_ned[0]), float(e.wind_ned[1]), float(e.wind_ned[2]),
            float(e.wind_var_horiz), math.nan, float(alt), float(e.wind_horiz_accuracy), math.nan)]


def _pressure_altitude(p: float) -> float:
    from controller.model.atmosphere import pressure_altitude

    return float(pressure_altitude(p))
