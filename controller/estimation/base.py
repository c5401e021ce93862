"""The estimator interface: what the control law flies on, made from what the vehicle measures.

The controller process hands every state message to an :class:`Estimator`
before the autopilot sees it; the autopilot and the control laws use only the
estimate. :class:`~controller.estimation.truth.TruthEstimator` passes the
simulator's true state through (the paper's setting, Section VI);
:class:`~controller.estimation.ekf.Ekf` fuses the simulated sensors that
come with the state (a ``SensedStateMsg``: ``update(t, x, meas)``, ``meas``
the block of :mod:`controller.model.measurements`) and never reads ``x``
after :meth:`Estimator.reset`. A plain ``StateMsg`` is handed over as
``update(t, x)``; an estimator with ``needs_measurements`` cannot fly on
one and the controller says so.

``landed`` is what the controller's land detector says (the pilot's
``landed`` when it has one, else the state message's ``on_ground``): an
estimator may constrain its velocity while landed (PX4 EKF2's zero-velocity
update). :meth:`Estimator.health` is its snapshot of its own estimate
(:class:`~controller.estimation.health.EstimatorHealth`), read by the
failsafe, the ground status and the log.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from controller.estimation.health import EstimatorHealth

__all__ = ["Estimator", "make_estimator", "ESTIMATORS"]

ESTIMATORS = ("truth", "ekf")


@runtime_checkable
class Estimator(Protocol):
    """State in, estimate out, once per control period, on simulated time."""

    name: str

    def reset(self, t: float, x: np.ndarray) -> None:
        """Start again from the state ``x`` (16,) at ``t`` (s): a new flight or a restarted process."""

    def update(self, t: float, x: np.ndarray, meas: np.ndarray | None = None, landed: bool = False) -> np.ndarray:
        """The estimate (16, layout of :mod:`controller.model.state`) at ``t`` from the message's ``x``
        and, when the simulator sends sensors, the period's samples ``meas``; ``landed``: the vehicle rests
        on the ground (the controller's land detector)."""

    def health(self) -> EstimatorHealth:
        """What the estimator says of its estimate now (validity, accuracy, test ratios, status)."""


def make_estimator(name: str, **config) -> Estimator:
    """``"truth"`` (:class:`~controller.estimation.truth.TruthEstimator`) or ``"ekf"``
    (:class:`~controller.estimation.ekf.Ekf`, ``config`` the :class:`~controller.estimation.ekf.EkfConfig` fields)."""
    if name == "truth":
        from controller.estimation.truth import TruthEstimator

        return TruthEstimator()
    if name == "ekf":
        from controller.estimation.ekf import Ekf, EkfConfig

        return Ekf(EkfConfig(**config))
    raise ValueError(f"estimator {name!r}: one of {', '.join(ESTIMATORS)}")
