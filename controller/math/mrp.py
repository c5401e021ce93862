"""Modified Rodrigues parameters: the attitude algebra of Section II-A.

Convention (see ``shared/paper/NOTES.md``): earth frame NED, body frame FRD.
``C(sigma)`` of eq. (6) is the earth-to-body matrix, so the body-to-earth
attitude used in the thrust term of eq. (5) is ``R = C(sigma)^T``.
``sigma = r tan(phi/4)`` for a rotation of ``phi`` about the unit axis ``r``.

Every function is compiled with numba (``cache=True``) and works on
``float64`` 3-vectors; they are called from the plant and controller kernels
as well as from plain Python.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "skew",
    "dcm",
    "body_to_earth",
    "thrust_axis_ned",
    "kinematics_matrix",
    "kinematics_matrix_inv",
    "kinematics_matrix_dot",
    "compose",
    "error",
    "inverse",
    "shadow",
    "to_quaternion",
    "from_quaternion",
    "from_dcm",
    "to_euler",
    "quaternion_of",
    "euler_of",
]


@njit(cache=True)
def skew(v):
    """Return ``[v x]``, the cross-product matrix, ``skew(a) @ b == a x b``."""
    out = np.zeros((3, 3))
    out[0, 1] = -v[2]
    out[0, 2] = v[1]
    out[1, 0] = v[2]
    out[1, 2] = -v[0]
    out[2, 0] = -v[1]
    out[2, 1] = v[0]
    return out


@njit(cache=True)
def dcm(sigma):
    """Earth-to-body direction cosine matrix ``C(sigma)``, eq. (6)."""
    s2 = sigma[0] * sigma[0] + sigma[1] * sigma[1] + sigma[2] * sigma[2]
    den = (1.0 + s2) * (1.0 + s2)
    a = 4.0 * (1.0 - s2) / den
    b = 8.0 / den
    S = skew(sigma)
    return np.eye(3) - a * S + b * (S @ S)


@njit(cache=True)
def thrust_axis_ned(s0, s1, s2):
    """``R e3`` (the body z axis in NED) for ``R = C(sigma)^T``, eq. (6).

    ``R = I + a [s x] + b [s x]^2`` with ``a = 4 (1 - s.s) / (1 + s.s)^2``,
    ``b = 8 / (1 + s.s)^2``; ``[s x] e3 = (s1, -s0, 0)`` and
    ``[s x]^2 e3 = (s0 s2, s1 s2, -(s0^2 + s1^2))``.
    """
    s2n = s0 * s0 + s1 * s1 + s2 * s2
    den = 1.0 + s2n
    den = den * den
    a = 4.0 * (1.0 - s2n) / den
    b = 8.0 / den
    return (a * s1 + b * s0 * s2, -a * s0 + b * s1 * s2, 1.0 - b * (s0 * s0 + s1 * s1))


@njit(cache=True)
def body_to_earth(sigma):
    """Body-to-earth rotation ``R = C(sigma)^T`` (the ``R`` of eq. 5)."""
    return dcm(sigma).T.copy()


@njit(cache=True)
def kinematics_matrix(sigma):
    """``G(sigma)`` of eq. (4): ``sigma_dot = G(sigma) omega_body``."""
    s2 = sigma[0] * sigma[0] + sigma[1] * sigma[1] + sigma[2] * sigma[2]
    return 0.5 * (0.5 * (1.0 - s2) * np.eye(3) + skew(sigma) + np.outer(sigma, sigma))


@njit(cache=True)
def kinematics_matrix_inv(sigma):
    """``G(sigma)^-1 = 16 / (1 + |sigma|^2)^2 G(sigma)^T`` (``B`` of Section IV-B)."""
    s2 = sigma[0] * sigma[0] + sigma[1] * sigma[1] + sigma[2] * sigma[2]
    return (16.0 / ((1.0 + s2) * (1.0 + s2))) * kinematics_matrix(sigma).T


@njit(cache=True)
def kinematics_matrix_dot(sigma, sigma_dot):
    """Time derivative of ``G(sigma)`` along ``sigma_dot``."""
    sd = sigma[0] * sigma_dot[0] + sigma[1] * sigma_dot[1] + sigma[2] * sigma_dot[2]
    return 0.5 * (
        -sd * np.eye(3)
        + skew(sigma_dot)
        + np.outer(sigma_dot, sigma)
        + np.outer(sigma, sigma_dot)
    )


@njit(cache=True)
def compose(s1, s2):
    """MRP product ``s1 (+) s2`` of eq. (8): ``C(s1 (+) s2) = C(s1) C(s2)``."""
    n1 = s1[0] * s1[0] + s1[1] * s1[1] + s1[2] * s1[2]
    n2 = s2[0] * s2[0] + s2[1] * s2[1] + s2[2] * s2[2]
    dot = s1[0] * s2[0] + s1[1] * s2[1] + s1[2] * s2[2]
    cross = np.cross(s1, s2)
    den = 1.0 + n1 * n2 - 2.0 * dot
    return ((1.0 - n2) * s1 + (1.0 - n1) * s2 - 2.0 * cross) / den


@njit(cache=True)
def error(sigma, sigma_d):
    """The attitude error ``sigma (+) sigma_d^-1`` of eq. (7) in the shadow set: ``C(e) = C(sigma) C(sigma_d)^T``.

    Defined for every pair: the product (8) is singular when the two
    rotations add up to a full turn (both near 180 deg apart the same way,
    e.g. yaw +180 and -180 deg, the same attitude), where its denominator
    ``1 + |s1|^2 |s2|^2 - 2 s1.s2`` goes to 0; below 0.5 the shadow of
    ``sigma_d^-1`` (the same attitude) is composed instead, whose denominator
    is then above 0.5 (``den + |s2|^2 den' = (1 + |s1|^2)(1 + |s2|^2)``).
    Elsewhere it is exactly ``shadow(compose(sigma, -sigma_d))``.
    """
    m = -sigma_d
    n1 = sigma[0] * sigma[0] + sigma[1] * sigma[1] + sigma[2] * sigma[2]
    n2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2]
    dot = sigma[0] * m[0] + sigma[1] * m[1] + sigma[2] * m[2]
    if 1.0 + n1 * n2 - 2.0 * dot < 0.5:
        m = -m / n2
    return shadow(compose(sigma, m))


@njit(cache=True)
def inverse(sigma):
    """Inverse attitude, ``sigma^-1 = -sigma`` (Section II-B)."""
    return -sigma


@njit(cache=True)
def shadow(sigma):
    """Map to the shadow set when ``|sigma| > 1``: ``-sigma / |sigma|^2``.

    Both describe the same attitude; keeping ``|sigma| <= 1`` keeps the
    parameters bounded (the singularity is at a full turn, ``|sigma| -> inf``).
    """
    s2 = sigma[0] * sigma[0] + sigma[1] * sigma[1] + sigma[2] * sigma[2]
    if s2 > 1.0:
        return -sigma / s2
    return sigma.copy()


@njit(cache=True)
def to_quaternion(sigma):
    """Hamilton quaternion ``[w, x, y, z]`` of the body-to-earth rotation ``R``.

    This is MAVLink's ``ATTITUDE_QUATERNION.q`` (body FRD to NED).
    """
    s2 = sigma[0] * sigma[0] + sigma[1] * sigma[1] + sigma[2] * sigma[2]
    q = np.empty(4)
    q[0] = (1.0 - s2) / (1.0 + s2)
    q[1] = 2.0 * sigma[0] / (1.0 + s2)
    q[2] = 2.0 * sigma[1] / (1.0 + s2)
    q[3] = 2.0 * sigma[2] / (1.0 + s2)
    return q


@njit(cache=True)
def from_quaternion(q):
    """MRP (inside the unit ball) of a Hamilton quaternion ``[w, x, y, z]``."""
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w = q[0] / n
    v = q[1:4] / n
    if w < 0.0:  # the shorter of the two equivalent rotations
        w = -w
        v = -v
    return v / (1.0 + w)


@njit(cache=True)
def from_dcm(R):
    """MRP of a body-to-earth rotation matrix ``R`` (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    q = np.empty(4)
    if tr > 0.0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    return from_quaternion(q)


@njit(cache=True)
def to_euler(sigma):
    """Roll, pitch, yaw (ZYX, rad) of ``R = C(sigma)^T``; for telemetry only."""
    R = body_to_earth(sigma)
    out = np.empty(3)
    out[0] = np.arctan2(R[2, 1], R[2, 2])
    out[1] = -np.arcsin(min(1.0, max(-1.0, R[2, 0])))
    out[2] = np.arctan2(R[1, 0], R[0, 0])
    return out


# ---- plain-Python twins, for callers outside the kernels (a numba call from Python costs microseconds) ----
def quaternion_of(s0: float, s1: float, s2: float) -> tuple[float, float, float, float]:
    """:func:`to_quaternion` of the MRP ``(s0, s1, s2)``, on Python floats."""
    n = s0 * s0 + s1 * s1 + s2 * s2
    k = 1.0 / (1.0 + n)
    return (1.0 - n) * k, 2.0 * s0 * k, 2.0 * s1 * k, 2.0 * s2 * k


def euler_of(s0: float, s1: float, s2: float) -> tuple[float, float, float]:
    """:func:`to_euler` (roll, pitch, yaw, ZYX) of the MRP ``(s0, s1, s2)``, on Python floats."""
    w, x, y, z = quaternion_of(s0, s1, s2)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw
