"""Desired attitude from the desired thrust vector: Theorem 1 of the paper, corrected.

The translational law produces the thrust vector ``delta = R_d e3 T_d``
(eq. 30), with ``R = C(sigma)^T`` body-to-earth (NED, FRD; see
``shared/paper/NOTES.md``). This module extracts

- ``T_d = |delta|``,
- ``sigma_d`` of eq. (17) with the sign corrected for ``R = C^T``:
  ``sigma_d = [-d2, d1, 0] / (2 T_d eta (1 + eta))``, ``eta = sqrt((1 + d3/T_d)/2)``,
  computed as ``[-d2, d1, 0] / (gamma + sqrt(2 T_d gamma))``, ``gamma = T_d + d3``
  (the same number; NOTES' identity), with ``sigma_d3 = 0`` (no yaw: the
  paper's choice in the proof of Theorem 1),
- ``omega_d = G(sigma_d)^-1 sigma_d_dot`` (replaces eqs. 18-19: the chain rule
  is exact, printed (19) is not),
- ``omega_d_dot = d/dt(G^-1) sigma_d_dot + G^-1 sigma_d_ddot
  = G^-1 (sigma_d_ddot - G_dot omega_d)`` (replaces eqs. 20-21, whose
  ``Gamma'`` is never given),

where ``sigma_d_dot``, ``sigma_d_ddot`` follow from ``delta_dot``,
``delta_ddot`` by differentiating the quotient above twice.

:func:`gamma_matrix` is the corrected ``Gamma(delta)`` of NOTES (19),
``omega_d = Gamma(delta) delta_dot`` (eq. 18 with ``delta_dot``, not ``delta``).

A reference heading (departure from the paper, which fixes ``sigma_d3 = 0``)
-------------------------------------------------------------------------------
:func:`desired_attitude_heading` generalises Theorem 1 to a heading ``psi_d``
with the tilt-torsion split: the attitude of Theorem 1 is the *tilt*
``R_t`` (the smallest rotation taking ``e3`` to ``delta / T_d``, about a
horizontal axis), and the heading is a *torsion* about the body z axis after
it::

    R_d = R_t R_z(psi),    C(sigma_d) = R_d^T = C(sigma_z) C(sigma_t),
    sigma_d = sigma_z (+) sigma_t     (eq. 8),  sigma_z = [0, 0, tan(psi / 4)]

so ``R_d e3 T_d = R_t e3 T_d = delta`` for every ``psi`` (the thrust the
translational law asks for is untouched) and ``psi = 0`` is Theorem 1 itself.
Differentiating ``R_d = R_t R_z`` with ``dR/dt = R [w x]`` gives, with
``w_t`` and ``w_t_dot`` the tilt's body rate and acceleration (Theorem 1's
``omega_d``, ``omega_d_dot``)::

    R_d [w_d x] = R_t [w_t x] R_z + R_t R_z [psi_dot e3 x]
    =>  w_d     = R_z^T w_t + psi_dot e3
        w_d_dot = R_z^T w_t_dot - psi_dot e3 x (R_z^T w_t) + psi_ddot e3

(``d/dt R_z^T = -[psi_dot e3 x] R_z^T``). ``psi`` is wrapped into
``(-pi, pi]`` before ``tan(psi / 4)`` (the two ends are the same attitude,
``sigma_z = +-e3``, shadows of each other); ``w_d`` and ``w_d_dot`` use
``cos psi``, ``sin psi`` and do not see the wrap. The torsion angle is the
ZYX Euler yaw in level flight; tilted by ``theta`` the Euler yaw of ``R_d``
differs from ``psi`` by at most ``atan((1 - cos theta) / (2 sqrt(cos theta)))``
(about ``theta^2 / 4``: 0.9 deg at the planner's 2.5 m/s^2, 14.3 deg of tilt),
a second-order term that vanishes in a hover.

Singularities and guards
------------------------
- ``T_d -> 0``: no attitude is defined. ``T_d`` is floored at :data:`T_MIN`
  (``delta`` is scaled up to that length, or taken as ``T_MIN e3`` when it is
  exactly zero), so every output stays finite.
- ``delta`` pointing up (``gamma = T_d + delta_3 -> 0``, body z up: inverted):
  ``sigma_d`` itself stays bounded (``|sigma_d| -> 1``) but its derivatives blow
  up through ``1/sqrt(gamma)``. ``gamma`` is floored at
  ``GAMMA_MIN_RATIO * T_d`` (about 2.6 deg from straight up), and while the
  floor is active gamma follows it (``gamma = GAMMA_MIN_RATIO T_d``). The outputs there
  are finite but not the exact derivatives; a VTOL flying inverted is outside
  this controller's envelope anyway.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.math.mrp import compose

__all__ = [
    "T_MIN",
    "GAMMA_MIN_RATIO",
    "desired_attitude",
    "desired_attitude_heading",
    "desired_sigma",
    "gamma_matrix",
    "g_mul",
    "g_inv_mul",
    "g_dot_mul",
    "dcm_mul",
]

#: N, floor on ``T_d = |delta|`` (below it the attitude is undefined).
T_MIN = 1e-3
#: floor on ``gamma / T_d = 1 + cos(tilt)``: keeps ``1/sqrt(gamma)`` finite when delta points up.
GAMMA_MIN_RATIO = 1e-3


# ---- allocation-light MRP products for the hot path (equal to controller.math.mrp's matrices
#      times a vector; 3x3 BLAS calls cost ~0.4-1 us each in numba, these ~0.05 us) -------


@njit(cache=True)
def g_mul(s, v):
    """``G(s) v`` of eq. (4) without forming ``G``."""
    s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    sv = s[0] * v[0] + s[1] * v[1] + s[2] * v[2]
    a = 0.5 * (1.0 - s2)
    out = np.empty(3)
    out[0] = 0.5 * (a * v[0] + s[1] * v[2] - s[2] * v[1] + s[0] * sv)
    out[1] = 0.5 * (a * v[1] + s[2] * v[0] - s[0] * v[2] + s[1] * sv)
    out[2] = 0.5 * (a * v[2] + s[0] * v[1] - s[1] * v[0] + s[2] * sv)
    return out


@njit(cache=True)
def g_inv_mul(s, v):
    """``G(s)^-1 v = 16/(1+|s|^2)^2 G(s)^T v`` without forming a matrix."""
    s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    sv = s[0] * v[0] + s[1] * v[1] + s[2] * v[2]
    a = 0.5 * (1.0 - s2)
    k = 8.0 / ((1.0 + s2) * (1.0 + s2))  # 16/(1+s2)^2 * 1/2
    out = np.empty(3)
    out[0] = k * (a * v[0] - s[1] * v[2] + s[2] * v[1] + s[0] * sv)
    out[1] = k * (a * v[1] - s[2] * v[0] + s[0] * v[2] + s[1] * sv)
    out[2] = k * (a * v[2] - s[0] * v[1] + s[1] * v[0] + s[2] * sv)
    return out


@njit(cache=True)
def g_dot_mul(s, sd, v):
    """``(dG/dt) v`` along ``s_dot = sd`` without forming a matrix."""
    ssd = s[0] * sd[0] + s[1] * sd[1] + s[2] * sd[2]
    sv = s[0] * v[0] + s[1] * v[1] + s[2] * v[2]
    sdv = sd[0] * v[0] + sd[1] * v[1] + sd[2] * v[2]
    out = np.empty(3)
    out[0] = 0.5 * (-ssd * v[0] + sd[1] * v[2] - sd[2] * v[1] + sd[0] * sv + s[0] * sdv)
    out[1] = 0.5 * (-ssd * v[1] + sd[2] * v[0] - sd[0] * v[2] + sd[1] * sv + s[1] * sdv)
    out[2] = 0.5 * (-ssd * v[2] + sd[0] * v[1] - sd[1] * v[0] + sd[2] * sv + s[2] * sdv)
    return out


@njit(cache=True)
def dcm_mul(s, v):
    """``C(s) v`` of eq. (6) without forming ``C``: ``v - a s x v + b s x (s x v)``."""
    s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    den = (1.0 + s2) * (1.0 + s2)
    a = 4.0 * (1.0 - s2) / den
    b = 8.0 / den
    c0 = s[1] * v[2] - s[2] * v[1]
    c1 = s[2] * v[0] - s[0] * v[2]
    c2 = s[0] * v[1] - s[1] * v[0]
    out = np.empty(3)
    out[0] = v[0] - a * c0 + b * (s[1] * c2 - s[2] * c1)
    out[1] = v[1] - a * c1 + b * (s[2] * c0 - s[0] * c2)
    out[2] = v[2] - a * c2 + b * (s[0] * c1 - s[1] * c0)
    return out


@njit(cache=True)
def desired_sigma(delta):
    """``(T_d, sigma_d)`` of eq. (17), sign corrected for ``R = C^T``, ``sigma_d3 = 0``.

    Guards as in the module docstring; ``mrp.body_to_earth(sigma_d) @ e3 * T_d == delta``
    away from the guards.
    """
    T, d1, d2, d3 = _guarded(delta)
    g = max(T + d3, GAMMA_MIN_RATIO * T)
    D = g + math.sqrt(2.0 * T * g)  # = 2 T eta (1 + eta)
    s = np.zeros(3)
    s[0] = -d2 / D
    s[1] = d1 / D
    return T, s


@njit(cache=True)
def _guarded(delta):
    T = math.sqrt(delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2])
    if T >= T_MIN:
        return T, delta[0], delta[1], delta[2]
    if T == 0.0:
        return T_MIN, 0.0, 0.0, T_MIN
    k = T_MIN / T
    return T_MIN, delta[0] * k, delta[1] * k, delta[2] * k


@njit(cache=True)
def desired_attitude(delta, delta_dot, delta_ddot):
    """Theorem 1 (corrected): desired thrust, attitude, rate and angular acceleration.

    Parameters
    ----------
    delta, delta_dot, delta_ddot : float64[3]
        ``R_d e3 T_d`` (N, NED) and its first two time derivatives (N/s, N/s^2).

    Returns
    -------
    T_d : float
        ``|delta|`` (floored at :data:`T_MIN`), N.
    sigma_d : float64[3]
        Desired attitude MRP, eq. (17) corrected, ``sigma_d3 = 0``.
    omega_d : float64[3]
        ``G(sigma_d)^-1 sigma_d_dot``, body, rad/s.
    omega_d_dot : float64[3]
        ``G^-1 (sigma_d_ddot - G_dot omega_d)``, body, rad/s^2.
    """
    T, d1, d2, d3 = _guarded(delta)
    p1 = delta_dot[0]
    p2 = delta_dot[1]
    p3 = delta_dot[2]
    a1 = delta_ddot[0]
    a2 = delta_ddot[1]
    a3 = delta_ddot[2]
    # T_d and its derivatives, eq. (25): T_dot = delta . delta_dot / T
    T_dot = (d1 * p1 + d2 * p2 + d3 * p3) / T
    T_ddot = (p1 * p1 + p2 * p2 + p3 * p3 + d1 * a1 + d2 * a2 + d3 * a3 - T_dot * T_dot) / T
    g = T + d3
    g_dot = T_dot + p3
    g_ddot = T_ddot + a3
    g_floor = GAMMA_MIN_RATIO * T
    if g < g_floor:  # delta within ~2.6 deg of straight up: freeze gamma at its floor
        g = g_floor
        g_dot = GAMMA_MIN_RATIO * T_dot
        g_ddot = GAMMA_MIN_RATIO * T_ddot
    # q = sqrt(2 T gamma) and its derivatives
    q = math.sqrt(2.0 * T * g)
    q_dot = (T_dot * g + T * g_dot) / q
    q_ddot = (T_ddot * g + 2.0 * T_dot * g_dot + T * g_ddot - q_dot * q_dot) / q
    # denominator D = gamma + q = 2 T eta (1 + eta)
    D = g + q
    D_dot = g_dot + q_dot
    D_ddot = g_ddot + q_ddot
    iD = 1.0 / D
    # numerator n = [-d2, d1, 0]; sigma = n / D
    n0, n1 = -d2, d1
    nd0, nd1 = -p2, p1
    ndd0, ndd1 = -a2, a1
    r = D_dot * iD
    sigma = np.zeros(3)
    sigma_dot = np.zeros(3)
    sigma_ddot = np.zeros(3)
    sigma[0] = n0 * iD
    sigma[1] = n1 * iD
    sigma_dot[0] = (nd0 - sigma[0] * D_dot) * iD
    sigma_dot[1] = (nd1 - sigma[1] * D_dot) * iD
    # d2/dt2 (n/D) = n''/D - 2 n' D'/D^2 - n D''/D^2 + 2 n D'^2/D^3
    sigma_ddot[0] = (ndd0 - 2.0 * nd0 * r - n0 * D_ddot * iD + 2.0 * n0 * r * r) * iD
    sigma_ddot[1] = (ndd1 - 2.0 * nd1 * r - n1 * D_ddot * iD + 2.0 * n1 * r * r) * iD
    omega = g_inv_mul(sigma, sigma_dot)
    omega_dot = g_inv_mul(sigma, sigma_ddot - g_dot_mul(sigma, sigma_dot, omega))
    return T, sigma, omega, omega_dot


@njit(cache=True)
def desired_attitude_heading(delta, delta_dot, delta_ddot, psi, psi_dot, psi_ddot):
    """:func:`desired_attitude` with the heading ``psi`` (rad) and its rates (rad/s, rad/s^2).

    The tilt-torsion generalisation of the module docstring: the same ``T_d``;
    ``sigma_d = [0, 0, tan(psi/4)] (+) sigma_t``; ``omega_d`` and
    ``omega_d_dot`` by the exact chain rule through ``psi_dot``, ``psi_ddot``.
    With ``psi = psi_dot = psi_ddot = 0`` it returns :func:`desired_attitude`'s
    numbers themselves (Theorem 1, bit for bit).
    """
    T, st, wt, wtd = desired_attitude(delta, delta_dot, delta_ddot)
    if psi == 0.0 and psi_dot == 0.0 and psi_ddot == 0.0:
        return T, st, wt, wtd
    two_pi = 2.0 * math.pi
    pw = psi - two_pi * math.floor((psi + math.pi) / two_pi)  # (-pi, pi]
    if pw == -math.pi:
        pw = math.pi
    sz = np.zeros(3)
    sz[2] = math.tan(0.25 * pw)
    sigma = compose(sz, st)
    c = math.cos(psi)
    s = math.sin(psi)
    # R_z(psi)^T v = [c v0 + s v1, -s v0 + c v1, v2]
    r0 = c * wt[0] + s * wt[1]
    r1 = -s * wt[0] + c * wt[1]
    omega = np.empty(3)
    omega[0] = r0
    omega[1] = r1
    omega[2] = wt[2] + psi_dot
    omega_dot = np.empty(3)
    omega_dot[0] = c * wtd[0] + s * wtd[1] + psi_dot * r1  # - psi_dot e3 x (R_z^T w_t) = psi_dot [r1, -r0, 0]
    omega_dot[1] = -s * wtd[0] + c * wtd[1] - psi_dot * r0
    omega_dot[2] = wtd[2] + psi_ddot
    return T, sigma, omega, omega_dot


@njit(cache=True)
def gamma_matrix(delta):
    """Corrected ``Gamma(delta)`` of NOTES (19) for ``R = C^T``: ``omega_d = Gamma delta_dot``.

    ``Gamma = 1/(T^2 gamma) [[d1 d2, d2^2 - T gamma, d2 gamma],
    [T gamma - d1^2, -d1 d2, -d1 gamma], [d2 T, -d1 T, 0]]`` (printed (19)
    rotates the vehicle on a pure thrust change). Same guards as
    :func:`desired_attitude`.
    """
    T, d1, d2, d3 = _guarded(delta)
    g = max(T + d3, GAMMA_MIN_RATIO * T)
    k = 1.0 / (T * T * g)
    out = np.empty((3, 3))
    out[0, 0] = k * d1 * d2
    out[0, 1] = k * (d2 * d2 - T * g)
    out[0, 2] = k * d2 * g
    out[1, 0] = k * (T * g - d1 * d1)
    out[1, 1] = -k * d1 * d2
    out[1, 2] = -k * d1 * g
    out[2, 0] = k * d2 * T
    out[2, 1] = -k * d1 * T
    out[2, 2] = 0.0
    return out
