"""Allan deviation: the statistic a sensor's noise parameters are read from (IEEE Std 952).

:func:`overlapping_adev` estimates it from a record; :func:`model_avar` gives
what the noise model of :mod:`sitl.sensors.imu` predicts: white noise of
density ``N`` contributes ``N^2 / tau``, a first-order Gauss-Markov bias
driven by white noise of density ``K`` with correlation time ``T_c``
contributes ``(K^2 T_c^2 / tau) (1 - T_c / (2 tau) (3 - 4 e^{-tau/T_c} + e^{-2 tau/T_c}))``
(which is ``K^2 tau / 3``, the rate random walk, for ``tau << T_c``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["overlapping_adev", "model_avar"]


def overlapping_adev(y: np.ndarray, tau0: float, m: np.ndarray) -> np.ndarray:
    """Overlapping Allan deviation of the rate samples ``y`` (spaced ``tau0`` s) at ``tau = m tau0``.

    ``y`` may be (n,) or (n, k) for k independent channels (one deviation per channel).
    """
    y = np.asarray(y, dtype=float)
    theta = np.concatenate([np.zeros((1,) + y.shape[1:]), np.cumsum(y, axis=0)]) * tau0  # integrated
    out = []
    for mm in np.asarray(m, dtype=int):
        tau = mm * tau0
        d = theta[2 * mm:] - 2.0 * theta[mm:-mm] + theta[:-2 * mm]
        out.append(np.sqrt(np.mean(d * d, axis=0) / (2.0 * tau * tau)))
    return np.array(out)


def model_avar(tau: np.ndarray, noise_density: float, bias_random_walk: float = 0.0,
               correlation_time: float = 0.0) -> np.ndarray:
    """Allan variance the IMU noise model predicts at ``tau`` (s) (module docstring)."""
    tau = np.asarray(tau, dtype=float)
    white = noise_density ** 2 / tau
    k2 = bias_random_walk ** 2
    if k2 == 0.0:
        return white
    if correlation_time <= 0.0:
        return white + k2 * tau / 3.0
    tc = correlation_time
    x = tau / tc
    gm = k2 * tc * tc / tau * (1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x))
    return white + gm
