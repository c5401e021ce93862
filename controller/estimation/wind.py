"""The wind, read back from the translational ESO: its disturbance estimate through the drag model.

The repaired law's ESO estimates the compound disturbance ``d1'`` (m/s^2,
NED) the vehicle feels. In the wind that is mostly drag, and PX4's
multirotor drag model (:mod:`sitl.physics.wind`'s, EKF2_MCOEF and
EKF2_BCOEF_X/Y) turned around gives the horizontal airspeed::

    |a_h| = mu s + k s^2,   s = |v_air,h|,   k = rho / (2 B)
    v_air,h = -a_h s / |a_h|,    wind_h = v_h - v_air,h

with ``a_h`` the horizontal part of the ESO estimate and ``v_h`` the
estimated velocity. Only the horizontal wind is estimated (as PX4 does from
drag): the vertical disturbance also holds the thrust model's error. The
estimate is smoothed with a first-order filter (``smoothing`` s);
``var_horiz`` is the variance of the estimate about its smoothed mean
(MAVLink WIND_COV's "variability"), ``horiz_accuracy`` the estimated
velocity's 1-sigma. An approximation: the compound disturbance also holds
the mass model's error and any other force; the README says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.params import check_fields

__all__ = ["WindConfig", "WindEstimator"]


@dataclass(frozen=True)
class WindConfig:
    momentum_drag: float = 0.15  # 1/s, rotor momentum drag; PX4 EKF2_MCOEF
    ballistic: float = 100.0  # kg/m^2, m / (Cd A) horizontally; PX4 EKF2_BCOEF_X, EKF2_BCOEF_Y
    air_density: float = 1.17  # kg/m^3, the standard atmosphere's at 488 m (PX4's SITL home)
    smoothing: float = 1.0  # s, time constant of the smoothing filter

    def __post_init__(self) -> None:
        check_fields(self, positive=("ballistic", "air_density", "smoothing"))


class WindEstimator:
    """``update(t, v_ned, dist_accel_ned, vel_sd)`` -> ``(wind_ned, var_horiz, horiz_accuracy)`` (module docstring)."""

    def __init__(self, config: WindConfig = WindConfig()) -> None:
        self.config = config
        self._k = 0.5 * config.air_density / config.ballistic
        self._t: float | None = None
        self.wind = np.zeros(3)
        self.var_horiz = 0.0

    def airspeed_h(self, accel_h: np.ndarray) -> np.ndarray:
        """The horizontal airspeed (m/s, NED) whose drag is the horizontal acceleration ``accel_h`` (m/s^2)."""
        a = float(math.hypot(accel_h[0], accel_h[1]))
        if a < 1e-9:
            return np.zeros(2)
        mu, k = self.config.momentum_drag, self._k
        s = (-mu + math.sqrt(mu * mu + 4.0 * k * a)) / (2.0 * k)
        return -np.asarray(accel_h[0:2], dtype=float) * (s / a)

    def update(self, t: float, v_ned: np.ndarray, dist_accel_ned: np.ndarray, vel_sd: np.ndarray):
        raw = np.zeros(3)
        raw[0:2] = np.asarray(v_ned[0:2], dtype=float) - self.airspeed_h(dist_accel_ned)
        if not np.all(np.isfinite(raw)):
            raw = self.wind.copy()
        if self._t is None or not t > self._t:
            a = 1.0 if self._t is None else 0.0
        else:
            a = 1.0 - math.exp(-(t - self._t) / self.config.smoothing)
        self._t = t if self._t is None or t > self._t else self._t
        self.wind = self.wind + a * (raw - self.wind)
        d = raw[0:2] - self.wind[0:2]
        self.var_horiz += a * (float(d @ d) - self.var_horiz)
        acc = float(math.hypot(vel_sd[0], vel_sd[1]))
        return self.wind.copy(), self.var_horiz, acc
