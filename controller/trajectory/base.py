"""The reference-trajectory interface.

A trajectory is sampled at a time and returns the reference vector of
:mod:`controller.model.state` (``REF_*`` layout): position, velocity, acceleration,
jerk and snap in NED, then yaw, yaw rate and yaw acceleration. Controllers
built on differential flatness (Theorem 1, Lee et al. 2010) need the
derivatives up to snap to form the desired angular acceleration.
"""

from __future__ import annotations

import abc
import math

import numpy as np

from controller.model.state import REF_POS, REF_YAW, REFERENCE_SIZE

__all__ = ["Trajectory", "Hover"]


class Trajectory(abc.ABC):
    """Position and derivatives to 4th order, yaw optional (zero when unused)."""

    #: Seconds the trajectory lasts; ``math.inf`` for one without an end.
    duration: float = math.inf

    @abc.abstractmethod
    def sample(self, t: float) -> np.ndarray:
        """The reference vector (18,) at time ``t`` (s); held constant past ``duration``."""


class Hover(Trajectory):
    """Stand still at ``pos_ned`` (m) with heading ``yaw`` (rad)."""

    def __init__(self, pos_ned, yaw: float = 0.0) -> None:
        self._ref = np.zeros(REFERENCE_SIZE)
        self._ref[REF_POS] = np.asarray(pos_ned, dtype=float)
        self._ref[REF_YAW] = yaw

    def sample(self, t: float) -> np.ndarray:
        return self._ref.copy()
