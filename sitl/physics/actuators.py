"""First-order thrust and torque actuators, eq. (16), with saturation.

The actuator error dynamics of eq. (16) (sign as in (16); (10) has it
flipped, see ``shared/paper/NOTES.md``) are a first-order lag towards the
(saturated) command::

    dT/dt   = (T_d   - T)   / thrust_lag,   thrust_lag = eps2 t_T   / K_T
    dtau/dt = (tau_d - tau) / torque_lag,   torque_lag = eps2 t_tau / K_tau

The plant holds the command over a step (zero-order hold), so the lag is
solved exactly: ``T(t0 + h) = T_d + (T(t0) - T_d) exp(-h / lag)``.
Departure from a numerical integration of the lag: the exact solution is used
at every RK4 stage time, so the rigid body sees the true actuator output and
the controller's nominal actuator model (exact ZOH) matches it sample for sample.

Saturation: the command is clipped to ``[0, thrust_max]`` N and to
``[-torque_max, torque_max]`` N m per body axis (``VehicleModel``) before it
enters the lag, so the actuator output stays inside the same bounds.

Motor failures (:func:`motors_failed`, PX4's ``MAV_CMD_INJECT_FAILURE``
motor off): the wrench is spread over the four rotors of PX4's quadrotor X
(``quad_x``: 1 front right and 2 rear left counter-clockwise, 3 front left
and 4 rear right clockwise), each at most ``thrust_max / 4``, with the arm and
the yaw moment coefficient that make two rotors at full thrust give
``torque_max``; a stopped rotor gives nothing and the others are not told
(no reallocation: the controller flies on, as PX4 without failure handling).
Without a failure the wrench is the command, as above.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["saturate_thrust", "saturate_torque", "lag_decay", "lag_response", "FirstOrderLag", "motors_failed",
           "N_MOTORS"]

N_MOTORS = 4  # PX4 quad_x


@njit(cache=True)
def saturate_thrust(thrust_d, thrust_max):
    """Clip a thrust command to ``[0, thrust_max]`` N (a rotor cannot push down)."""
    if thrust_d < 0.0:
        return 0.0
    if thrust_d > thrust_max:
        return thrust_max
    return thrust_d


@njit(cache=True)
def saturate_torque(torque_d, torque_max):
    """Clip one body-axis torque command to ``[-torque_max, torque_max]`` N m."""
    if torque_d < -torque_max:
        return -torque_max
    if torque_d > torque_max:
        return torque_max
    return torque_d


@njit(cache=True)
def lag_decay(h, lag):
    """``exp(-h / lag)``: the fraction of the actuator error left after ``h`` s."""
    return math.exp(-h / lag)


@njit(cache=True)
def lag_response(value0, command, decay):
    """Exact first-order response: ``command + (value0 - command) * decay``, eq. (16)."""
    return command + (value0 - command) * decay


@njit(cache=True)
def motors_failed(thrust, tx, ty, tz, stopped, thrust_max, torque_max):
    """The wrench ``(T, tau)`` four rotors deliver for the (saturated) command when the rotors in the bit mask
    ``stopped`` (bit 0: motor 1) give no thrust (module docstring)."""
    f_max = thrust_max / N_MOTORS
    d = torque_max / (2.0 * f_max)  # m: arm (times sin 45 deg) and N m/N yaw moment coefficient alike
    a = tx / d
    b = ty / d
    y = tz / d
    f = (0.25 * (thrust - a + b + y), 0.25 * (thrust + a - b + y),
         0.25 * (thrust + a + b - y), 0.25 * (thrust - a - b - y))
    g = [0.0, 0.0, 0.0, 0.0]
    for i in range(N_MOTORS):
        if not (stopped >> i) & 1:
            g[i] = min(max(f[i], 0.0), f_max)
    return (g[0] + g[1] + g[2] + g[3], d * (-g[0] + g[1] + g[2] - g[3]), d * (g[0] - g[1] + g[2] - g[3]),
            d * (g[0] + g[1] - g[2] - g[3]))


class FirstOrderLag:
    """A scalar first-order lag with saturation, for tests and plain-Python use.

    Parameters
    ----------
    lag : float
        Time constant, s (``eps2 t_T / K_T`` of eq. 16).
    lo, hi : float
        Saturation bounds applied to the command.
    value : float
        Initial output.
    """

    def __init__(self, lag: float, lo: float, hi: float, value: float = 0.0) -> None:
        if not lag > 0:
            raise ValueError("lag must be positive")
        self.lag = float(lag)
        self.lo = float(lo)
        self.hi = float(hi)
        self.value = float(value)

    def step(self, command: float, h: float) -> float:
        """Hold ``command`` for ``h`` s; returns the new output."""
        c = min(self.hi, max(self.lo, float(command)))
        self.value = lag_response(self.value, c, lag_decay(h, self.lag))
        return self.value
