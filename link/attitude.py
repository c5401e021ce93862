"""Attitude conversions at telemetry rate, in plain Python (no JIT in the adapter's process).

The controller's MRP algebra (:mod:`controller.math.mrp`) is compiled with
numba; loading it costs the adapter about two seconds at its first use (far
more on a loaded machine), a stall in the middle of a session. The adapter
needs only a few conversions a few dozen times a second, so it calls the
kernels' pure-Python bodies (``.py_func``) where they call no other kernel,
and the quaternion formulas below otherwise: a few microseconds each.
"""

from __future__ import annotations

import math

import numpy as np

from controller.math import mrp

__all__ = ["quaternion", "mrp_of_quaternion", "euler", "body_to_ned"]

_to_quaternion = mrp.to_quaternion.py_func
_from_quaternion = mrp.from_quaternion.py_func


def quaternion(sigma) -> np.ndarray:
    """Hamilton quaternion ``[w, x, y, z]`` (body FRD -> NED) of the MRP ``sigma``."""
    return _to_quaternion(np.asarray(sigma, dtype=float))


def mrp_of_quaternion(q) -> np.ndarray:
    """The MRP (inside the unit ball) of the quaternion ``q`` ``[w, x, y, z]``."""
    return _from_quaternion(np.asarray(q, dtype=float))


def euler(sigma) -> np.ndarray:
    """Roll, pitch, yaw (ZYX, rad) of the MRP ``sigma``, from its quaternion."""
    w, x, y, z = quaternion(sigma)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def body_to_ned(sigma, v) -> np.ndarray:
    """The body-frame vector ``v`` in NED: ``q v q*`` with ``q`` the attitude's quaternion."""
    w, x, y, z = quaternion(sigma)
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=float)
    return v + 2.0 * w * np.cross(u, v) + 2.0 * np.cross(u, np.cross(u, v))
