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

__all__ = ["Estimator", "make_estimator", "needs_sensors", "ESTIMATORS", "DEFAULT_ESTIMATOR", "FLIGHT_ESTIMATOR"]

#: The estimators by name (``--estimator``; ``sitl.api.Vehicle(estimator=...)``).
ESTIMATORS = ("truth", "ekf")
#: What a controller flies on unless told: the state it is given. The controller process
#: (``python -m controller``) and a test vehicle (:class:`sitl.api.Vehicle`) default to it, so a simulator
#: started without sensors is flown and a test's figures are the control law's alone.
DEFAULT_ESTIMATOR = "truth"
#: What a flight of the whole stack flies on unless told (``vtol-sitl up``, ``vtol-sitl fly``): the EKF on
#: the simulated sensors, as PX4 flies on its EKF2. The two defaults differ on purpose, each for its use.
FLIGHT_ESTIMATOR = "ekf"
_ON_SENSORS = ("ekf",)


def needs_sensors(name: str) -> bool:
    """Whether estimator ``name`` flies on the simulated sensors (the simulator must send them)."""
    return name in _ON_SENSORS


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
