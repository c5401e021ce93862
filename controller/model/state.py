"""Named layouts of the two vectors every part shares: the plant state and the reference.

The plant state ``x`` (16,) and the reference ``ref`` (18,) are flat float64
arrays so the numba kernels (plant, control laws, trajectories) read them
without allocating; these slices name their parts. The wire schema
(:mod:`controller.transport.wire`) imports them; nothing here knows the
transport.

Frames and units: NED about home (m, m/s, ...), attitude as the MRP of
``R = C(sigma)^T`` (body FRD to NED, :mod:`controller.math.mrp`), rates and
torques in body axes, thrust along ``-z_body``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "STATE_SIZE", "POS", "VEL", "SIGMA", "OMEGA", "THRUST", "TORQUE",
    "REFERENCE_SIZE", "REF_POS", "REF_VEL", "REF_ACC", "REF_JERK", "REF_SNAP",
    "REF_YAW", "REF_YAW_RATE", "REF_YAW_ACC", "REF_DERIVATIVES", "REF_YAW_DERIVATIVES",
    "state_vector", "reference_at_rest",
]

# ---- the plant state ----------------------------------------------------------
STATE_SIZE = 16
POS = slice(0, 3)  # pos_ned, m
VEL = slice(3, 6)  # vel_ned, m/s
SIGMA = slice(6, 9)  # MRP of R (body FRD -> NED), |sigma| <= 1
OMEGA = slice(9, 12)  # omega_body, rad/s
THRUST = 12  # actual thrust of the actuator, N
TORQUE = slice(13, 16)  # actual torque of the actuator, body, N m

# ---- the reference a controller tracks ----------------------------------------
# position and its derivatives up to snap (NED), then yaw and its first two derivatives
REFERENCE_SIZE = 18
REF_POS = slice(0, 3)  # m
REF_VEL = slice(3, 6)  # m/s
REF_ACC = slice(6, 9)  # m/s^2
REF_JERK = slice(9, 12)  # m/s^3
REF_SNAP = slice(12, 15)  # m/s^4
REF_YAW = 15  # rad (continuous: may leave (-pi, pi])
REF_YAW_RATE = 16  # rad/s
REF_YAW_ACC = 17  # rad/s^2
REF_DERIVATIVES = slice(3, 15)  # vel .. snap: all zero at rest
REF_YAW_DERIVATIVES = slice(16, 18)


def state_vector(pos_ned=(0.0, 0.0, 0.0), vel_ned=(0.0, 0.0, 0.0), sigma=(0.0, 0.0, 0.0),
                 omega_body=(0.0, 0.0, 0.0), thrust: float = 0.0, torque_body=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A plant state (16,) from its parts (m, m/s, MRP, rad/s, N, N m)."""
    x = np.zeros(STATE_SIZE)
    x[POS] = pos_ned
    x[VEL] = vel_ned
    x[SIGMA] = sigma
    x[OMEGA] = omega_body
    x[THRUST] = thrust
    x[TORQUE] = torque_body
    return x


def reference_at_rest(pos_ned, yaw: float = 0.0) -> np.ndarray:
    """A reference (18,) standing still at ``pos_ned`` (m) facing ``yaw`` (rad)."""
    ref = np.zeros(REFERENCE_SIZE)
    ref[REF_POS] = pos_ned
    ref[REF_YAW] = yaw
    return ref
