"""The estimator that is no estimator: the simulator's true state, passed through."""

from __future__ import annotations

import numpy as np

from controller.estimation.health import TRUTH, EstimatorHealth

__all__ = ["TruthEstimator"]


class TruthEstimator:
    """``update(t, x)`` returns ``x`` itself (no copy: the autopilot copies what it keeps); its health is always valid."""

    name = "truth"
    needs_measurements = False

    def reset(self, t: float, x: np.ndarray) -> None:
        pass

    def update(self, t: float, x: np.ndarray, meas: np.ndarray | None = None, landed: bool = False) -> np.ndarray:
        return x

    def health(self) -> EstimatorHealth:
        """Always valid, exact (:data:`controller.estimation.health.TRUTH`)."""
        return TRUTH
