"""TRACK: fly a given reference trajectory as it is (the paper's spiral, a scenario's reference)."""

from __future__ import annotations

from controller.autopilot.modes.base import FlightMode
from controller.model.enums import Mode

__all__ = ["Track"]


class Track(FlightMode):
    """``activate``'s parameter is the :class:`~controller.trajectory.base.Trajectory`, sampled at the simulated time."""

    mode = Mode.TRACK

    def activate(self, t, ref, params=None) -> None:
        self._trajectory = params

    @property
    def trajectory(self):
        return self._trajectory
