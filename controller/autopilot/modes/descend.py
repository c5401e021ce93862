"""DESCEND (PX4's nav state DESCEND, shown as AUTO.LAND): straight down, level, without a horizontal position.

PX4 falls back to it when a failsafe needs a landing and the position
estimate cannot carry a LAND (``failsafe/framework.cpp``: Land -> Descend);
its flight task (``FlightTaskDescend``) holds the attitude level and the
heading, and the vertical speed at ``MPC_LAND_SPEED`` while the vertical
velocity estimate is valid, else a constant downward acceleration of
0.15 m/s^2. So does this mode: an attitude setpoint into the control law's
rotational loop (no position reference at all), the thrust from PX4's
vertical velocity PI loop (``MPC_Z_VEL_P_ACC`` 4 1/s, ``MPC_Z_VEL_I_ACC``
2 1/s^2) on the estimate, or, without a valid vertical velocity, the hover
thrust less 0.15 m/s^2 (the integral, what the hover thrust was off by, kept),
as also while the estimator declares the vertical accelerometer bad
(departure: PX4 keeps flying the velocity estimate then). On ground contact
the thrust is at most half the hover thrust, so a bad estimate cannot lift
the vehicle again. The land detector's touchdown ends it ARMED, and the
vehicle disarms after ``COM_DISARM_LAND`` as after any landing.
"""

from __future__ import annotations

import math

import numpy as np

from controller.autopilot.modes.base import FlightMode, Transition
from controller.math.mrp import to_euler
from controller.model.enums import Mode
from controller.model.state import REF_YAW, SIGMA, VEL

__all__ = ["Descend", "Z_VEL_P_ACC", "Z_VEL_I_ACC", "BLIND_ACCEL"]

Z_VEL_P_ACC = 4.0  # 1/s, PX4 MPC_Z_VEL_P_ACC: vertical velocity error to acceleration
Z_VEL_I_ACC = 2.0  # 1/s^2, PX4 MPC_Z_VEL_I_ACC
BLIND_ACCEL = 0.15  # m/s^2 downward without a vertical velocity estimate (FlightTaskDescend)
GROUND_THRUST = 0.5  # of the hover thrust, at most, on the ground
_ACC_LIMIT = 3.0  # m/s^2, the most the loop asks up or down (PX4 MPC_ACC_UP_MAX / _DOWN_MAX's order)


def _yaw_mrp(yaw: float) -> np.ndarray:
    """The MRP of a level attitude heading ``yaw`` (rad): a rotation about down by ``yaw``."""
    return np.array([0.0, 0.0, math.tan(0.25 * yaw)])


class Descend(FlightMode):
    """Level, heading held, down at ``MPC_LAND_SPEED`` on the vertical velocity estimate (module docstring)."""

    mode = Mode.DESCEND

    def activate(self, t, ref, params=None) -> None:
        x = self.ctx.x
        if ref is not None:
            yaw = float(ref[REF_YAW])
        elif x is not None:
            yaw = float(to_euler(np.ascontiguousarray(x[SIGMA]))[2])
        else:
            yaw = 0.0
        self._sigma = _yaw_mrp(yaw)
        self._omega = np.zeros(3)
        self._integral = 0.0  # m/s^2 (the integral term, PX4's velocity controller's)
        self._t = t

    def _error(self) -> float | None:
        """m/s: MPC_LAND_SPEED less the vertical velocity estimate (None: no valid estimate, or one built on an
        accelerometer the estimator has declared bad)."""
        ctx = self.ctx
        health = ctx.health
        if ctx.x is None or not (health is None or (health.v_z_valid and not health.fs_bad_acc_vertical)):
            return None
        return ctx.settings.land_speed - float(ctx.x[VEL][2])

    @property
    def attitude_setpoint(self) -> tuple:
        ctx = self.ctx
        e = self._error()
        if e is not None:
            a_down = min(max(Z_VEL_P_ACC * e + self._integral, -_ACC_LIMIT), _ACC_LIMIT)
        else:
            a_down = BLIND_ACCEL + self._integral  # the integral holds what the hover thrust was off by
        thrust = ctx.hover_thrust_n * (1.0 - a_down / ctx.gravity)
        if ctx.on_ground:  # ground contact: half the hover thrust, the vehicle stays down (PX4's land detector)
            thrust = min(thrust, GROUND_THRUST * ctx.hover_thrust_n)
        return self._sigma, self._omega, max(thrust, 0.0)

    def update(self, t: float, on_ground: bool) -> Transition | None:
        e = self._error()
        if e is not None and not on_ground:
            self._integral = min(max(self._integral + Z_VEL_I_ACC * e * (t - self._t), -_ACC_LIMIT), _ACC_LIMIT)
        self._t = t
        return None
