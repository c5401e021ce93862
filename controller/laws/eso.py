"""Linear second-order extended state observer (ESO), eqs. (26) and (39), discretised.

Per axis, for a measured signal ``y`` whose derivative is ``y_dot = b + d``
with ``b`` a known (model) acceleration and ``d`` an unknown, slowly varying
disturbance, the continuous ESO is

    z1_dot = b + z2 + g1 (y - z1)
    z2_dot = g2 (y - z1)

with ``g1 = 2 w0``, ``g2 = w0^2`` (both poles at ``-w0``), so that
``z2 = g2/(s^2 + g1 s + g2) d`` (eqs. 28, 41). The translational loop uses it
with ``y = v~`` and ``b = g e3 - R e3 T/m0 - xi_d_ddot`` (eq. 26); the
rotational loop, in the consistent form of NOTES.md, with
``y = sigma~_dot = G(sigma~) w~`` and ``b = G(sigma~) J0^-1 tau`` (eq. 39
corrected: the printed form adds a torque to an angular acceleration).

Discretisation for the control period ``h``: the known input ``b`` is held
over the period (it is a control input under zero-order hold), so the
sampled plant is exactly ``y_{k+1} = y_k + h (b_k + d)`` for a constant ``d``.
The observer is the predictor for that sampled plant,

    z1_{k+1} = z1_k + h (b_k + z2_k) + L1 (y_k - z1_k)
    z2_{k+1} = z2_k + L2 (y_k - z1_k)

with ``L1 = 2 (1 - p)``, ``L2 = (1 - p)^2 / h``, ``p = exp(-w0 h)``: both error
poles at ``p``, the image of the continuous poles ``-w0``; for small
``w0 h``, ``L1 ~ g1 h`` and ``L2 ~ g2 h`` (the forward-Euler ESO). It is
stable for every ``w0 h`` and unbiased for a constant ``d`` whatever ``b``
does. (A ZOH solution of the continuous ESO with the measurement held is
not: it sees ``y`` as constant within each period and, for ``w0 h`` near 1,
drifts toward ``z2 = -b``.) ``z1_k``, ``z2_k`` are predictions from samples up
to ``k - 1``: use them at step ``k``, then call :func:`eso_step`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["eso_gains", "eso_discretize", "equivalent_gains", "eso_step"]


def eso_gains(w0: float) -> tuple[float, float]:
    """``(g1, g2) = (2 w0, w0^2)``: both observer poles at ``-w0`` (Section IV)."""
    return 2.0 * w0, w0 * w0


def eso_discretize(w0, h: float) -> np.ndarray:
    """Discrete gains for bandwidth(s) ``w0`` (rad/s, scalar or (3,)) and period ``h`` (s).

    Returns
    -------
    float64[3, 3]
        Per axis ``[L1, L2, h]`` (see the module docstring).
    """
    w = np.broadcast_to(np.asarray(w0, dtype=float), (3,))
    out = np.empty((3, 3))
    for i in range(3):
        p = math.exp(-float(w[i]) * h)
        out[i, 0] = 2.0 * (1.0 - p)
        out[i, 1] = (1.0 - p) ** 2 / h
        out[i, 2] = h
    return out


def equivalent_gains(mats: np.ndarray) -> np.ndarray:
    """Continuous-time equivalents ``(g1, g2) = (L1/h, L2/h)`` per axis, float64[3, 2]."""
    return mats[:, 0:2] / mats[:, 2:3]


@njit(cache=True)
def eso_step(z1, z2, b, y, mats):
    """Advance the three per-axis observers one period in place.

    Parameters
    ----------
    z1, z2 : float64[3]
        Observer states (prediction of ``y``, estimate of ``d``), updated in place.
    b : float64[3]
        Known part of ``y_dot``, held over the period.
    y : float64[3]
        Measured signal at the start of the period.
    mats : float64[3, 3]
        From :func:`eso_discretize`.
    """
    for i in range(3):
        e = y[i] - z1[i]
        z1[i] += mats[i, 2] * (b[i] + z2[i]) + mats[i, 0] * e
        z2[i] += mats[i, 1] * e
