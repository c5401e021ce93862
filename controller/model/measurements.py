"""The layout of one control period's sensor samples: a flat float64 array the estimator reads.

The simulator's sensors (:mod:`sitl.sensors`) fill it once per control
period, the wire (:class:`controller.transport.wire.SensedStateMsg`) carries
it beside the state, and the estimator (:mod:`controller.estimation.ekf`)
reads it in a numba kernel without allocating. Every sample carries its own
time (simulated s); the slow sensors always carry their latest sample and a
*new* flag that says whether it arrived during this period.

Layout (indices into the array of :data:`MEAS_SIZE` floats)::

    M_N_IMU   number of IMU samples this period (0 .. MAX_IMU)
    M_FLAGS   bits: PRESENT_* (the simulator has the sensor), NEW_* (a sample arrived this period)
    M_IMU     MAX_IMU rows of IMU_STRIDE: t, gyro x y z (rad/s, body FRD), accel x y z (m/s^2,
              specific force, body FRD: -g on z at rest and level)
    M_GPS     t (time of validity, s; the sample arrives GPS latency later), pos N E D (m, about
              home), vel N E D (m/s), eph, epv (m, 1-sigma accuracies the receiver reports), hdop,
              vdop, fix type (MAVLink GPS_FIX_TYPE: 0 no fix .. 3 3D), satellites used
    M_BARO    t, static pressure (Pa), temperature (deg C)
    M_MAG     t, field x y z (gauss, body FRD)

Units: SI except the magnetic field (gauss, as MAVLink and PX4 give it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "MAX_IMU", "IMU_STRIDE", "M_N_IMU", "M_FLAGS", "M_IMU", "M_GPS", "M_BARO", "M_MAG", "MEAS_SIZE",
    "GPS_SIZE", "BARO_SIZE", "MAG_SIZE",
    "I_T", "I_GYRO", "I_ACCEL",
    "G_T", "G_POS", "G_VEL", "G_EPH", "G_EPV", "G_HDOP", "G_VDOP", "G_FIX", "G_SATS",
    "B_T", "B_PRESSURE", "B_TEMPERATURE", "MG_T", "MG_FIELD",
    "PRESENT_IMU", "PRESENT_GPS", "PRESENT_BARO", "PRESENT_MAG", "NEW_GPS", "NEW_BARO", "NEW_MAG",
    "GPS_FIX_NONE", "GPS_FIX_2D", "GPS_FIX_3D",
    "empty_measurements", "imu_rows", "fill_checked", "FILL_ERRORS", "WIRE_DOUBLES_FIXED",
]

MAX_IMU = 16  # IMU samples per control period at most (1 kHz IMU, control down to 62.5 Hz)
IMU_STRIDE = 7
I_T, I_GYRO, I_ACCEL = 0, slice(1, 4), slice(4, 7)  # within one IMU row

GPS_SIZE = 13
G_T, G_POS, G_VEL, G_EPH, G_EPV, G_HDOP, G_VDOP, G_FIX, G_SATS = 0, slice(1, 4), slice(4, 7), 7, 8, 9, 10, 11, 12
BARO_SIZE = 3
B_T, B_PRESSURE, B_TEMPERATURE = 0, 1, 2
MAG_SIZE = 4
MG_T, MG_FIELD = 0, slice(1, 4)

M_N_IMU = 0
M_FLAGS = 1
M_IMU = 2
M_GPS = M_IMU + MAX_IMU * IMU_STRIDE
M_BARO = M_GPS + GPS_SIZE
M_MAG = M_BARO + BARO_SIZE
MEAS_SIZE = M_MAG + MAG_SIZE

PRESENT_IMU, PRESENT_GPS, PRESENT_BARO, PRESENT_MAG = 1, 2, 4, 8
NEW_GPS, NEW_BARO, NEW_MAG = 16, 32, 64

GPS_FIX_NONE, GPS_FIX_2D, GPS_FIX_3D = 0, 2, 3  # MAVLink GPS_FIX_TYPE


def empty_measurements() -> np.ndarray:
    """A zeroed block (no sample, no sensor present)."""
    return np.zeros(MEAS_SIZE)


def imu_rows(meas: np.ndarray) -> np.ndarray:
    """The IMU samples of a block as an ``(n, 7)`` view: t, gyro (3), accel (3)."""
    n = int(meas[M_N_IMU])
    return meas[M_IMU:M_IMU + n * IMU_STRIDE].reshape(n, IMU_STRIDE)


WIRE_DOUBLES_FIXED = 11 + BARO_SIZE + MAG_SIZE  # on the wire after the IMU rows: GPS (no fix type, satellites)
FILL_ERRORS = ("", "non-finite value", "IMU sample times out of order or after the state",
               "a sensor sample after the state", "negative GPS accuracy", "barometer pressure not positive")


@njit(cache=True)
def fill_checked(d, n, flags, fix, sats, t, meas):
    """Check a period's samples as they travel and copy them into the block ``meas``.

    ``d``: ``7 n`` IMU values, then GPS (t, pos, vel, eph, epv, hdop, vdop),
    barometer and magnetometer, float64; ``fix``, ``sats`` the GPS integers;
    ``t`` the state's time. Returns 0, or the index into :data:`FILL_ERRORS`
    of what is wrong (``meas`` then untouched): every value finite, IMU times
    in order and none after ``t``, no sample after ``t``, accuracies not
    negative, a positive pressure when there is a barometer.
    """
    k = IMU_STRIDE * n
    for i in range(d.shape[0]):
        if not math.isfinite(d[i]):
            return 1
    last = -math.inf
    for j in range(0, k, IMU_STRIDE):
        if not (last <= d[j] <= t):
            return 2
        last = d[j]
    if d[k] > t or d[k + 11 + B_T] > t or d[k + 11 + BARO_SIZE + MG_T] > t:
        return 3
    for i in range(k + 7, k + 11):
        if d[i] < 0.0:
            return 4
    if flags & PRESENT_BARO and not d[k + 11 + B_PRESSURE] > 0.0:
        return 5
    meas[M_N_IMU] = n
    meas[M_FLAGS] = flags
    for i in range(k):
        meas[M_IMU + i] = d[i]
    for i in range(11):
        meas[M_GPS + i] = d[k + i]
    meas[M_GPS + G_FIX] = fix
    meas[M_GPS + G_SATS] = sats
    for i in range(BARO_SIZE + MAG_SIZE):
        meas[M_BARO + i] = d[k + 11 + i]
    return 0
