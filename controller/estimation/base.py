"""The estimator interface: what the control law flies on, made from what the vehicle measures.

The controller process hands every state message to an :class:`Estimator`
before the autopilot sees it; the autopilot and the control laws use only the
estimate. :class:`~controller.estimation.truth.TruthEstimator` passes the
simulator's true state through (the paper's setting, Section VI); an
estimator fusing simulated sensors takes its place without changing the
autopilot or the laws.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Estimator"]


@runtime_checkable
class Estimator(Protocol):
    """State in, estimate out, once per control period, on simulated time."""

    name: str

    def reset(self, t: float, x: np.ndarray) -> None:
        """Start again from the state ``x`` (16,) at ``t`` (s): a new flight or a restarted process."""

    def update(self, t: float, x: np.ndarray) -> np.ndarray:
        """The estimate (16, layout of :mod:`controller.model.state`) at ``t`` from the message's ``x``."""
