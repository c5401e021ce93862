"""The paper's rising spiral, eq. (58), generalised to any radius, period, advance and offset."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from controller.trajectory.base import Trajectory
from controller.model.state import REFERENCE_SIZE

__all__ = ["SpiralShape", "Spiral"]


@dataclass(frozen=True)
class SpiralShape:
    """``xi_d = [v t, r sin(w t), r cos(w t) + c]`` about ``origin_ned`` (eq. 58).

    The paper's values: ``v = 0.5 m/s``, ``r = 5 m``, ``w = pi/25 rad/s``, ``c = -2 m``.
    With NED, ``z = r cos(w t) - 2`` oscillates between -7 m and 3 m: the paper's
    "rising" spiral is a helix about the north axis.
    """

    advance: float = 0.5  # m/s, along north
    radius: float = 5.0  # m
    omega: float = math.pi / 25.0  # rad/s
    offset_down: float = -2.0  # m, added to the down axis
    origin_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m


@njit(cache=True)
def _spiral(t, v, r, w, c, o0, o1, o2):
    out = np.zeros(18)
    s = math.sin(w * t)
    k = math.cos(w * t)
    out[0] = o0 + v * t
    out[1] = o1 + r * s
    out[2] = o2 + r * k + c
    out[3] = v
    out[4] = r * w * k
    out[5] = -r * w * s
    w2 = w * w
    out[7] = -r * w2 * s
    out[8] = -r * w2 * k
    w3 = w2 * w
    out[10] = -r * w3 * k
    out[11] = r * w3 * s
    w4 = w3 * w
    out[13] = r * w4 * s
    out[14] = r * w4 * k
    return out


class Spiral(Trajectory):
    """Eq. (58) by default; the reference for Section VI."""

    def __init__(self, shape: SpiralShape = SpiralShape(), duration: float = math.inf) -> None:
        self.shape = shape
        self.duration = duration
        s = shape
        self._args = (s.advance, s.radius, s.omega, s.offset_down, *s.origin_ned)

    def sample(self, t: float) -> np.ndarray:
        return _spiral(min(t, self.duration), *self._args)


assert REFERENCE_SIZE == 18
