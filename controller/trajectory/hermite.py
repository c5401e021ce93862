"""Pieces that join given states: degree-9 Hermite polynomials through position .. snap at each knot.

Where a reference must pass through known states (not only positions) the
piece between two knots is the one polynomial of degree 9 whose value and
first four derivatives match both ends, column by column (north, east,
down, yaw). Sampled by :class:`~controller.trajectory.min_snap.PiecewisePolynomial`'s
kernel like every other piece, so it joins the rest of a flight C^4.

Used for circles (an orbit, a mission's LOITER_TURNS: the exact circle's state
at knots a fraction of a turn apart; the interpolation error is below 1e-7
of the radius at 16 knots a turn) and for a join from the reference in force
to a moving target state (entering an orbit).
"""

from __future__ import annotations

import math

import numpy as np

from controller.trajectory.min_snap import NCOL, PiecewisePolynomial

__all__ = ["hermite_pieces", "circle_states", "join", "within_limits", "DERIVS"]

DERIVS = 5  # position .. snap


def _piece(h: float, d0: np.ndarray, d1: np.ndarray) -> np.ndarray:
    """Taylor coefficients (10, NCOL) of the degree-9 polynomial on ``[0, h]`` with derivatives ``d0``, ``d1`` (5, NCOL)."""
    coef = np.zeros((10, d0.shape[1]))
    fact = np.array([math.factorial(k) for k in range(DERIVS)], dtype=float)
    coef[:DERIVS] = d0 / fact[:, None]
    # the high half a5..a9 from the end conditions: sum_j C(j, k) a_j h^(j-k) k! = d1[k]
    A = np.zeros((DERIVS, DERIVS))
    for k in range(DERIVS):
        for jj, j in enumerate(range(DERIVS, 10)):
            A[k, jj] = math.perm(j, k) * h ** (j - k)
    rhs = d1.copy()
    for k in range(DERIVS):
        for j in range(DERIVS):
            if j >= k:
                rhs[k] -= math.perm(j, k) * h ** (j - k) * coef[j]
    coef[DERIVS:] = np.linalg.solve(A, rhs)
    return coef


def hermite_pieces(times, states) -> PiecewisePolynomial:
    """A reference through ``states[k]`` (5, NCOL: position .. snap of north, east, down, yaw) at ``times[k]``.

    The last piece holds nothing: the reference ends with the last knot's
    state extrapolated by its own Taylor polynomial, so callers append what
    follows (a hold, more pieces) or let the owner re-plan before it.
    """
    times = np.asarray(times, dtype=float)
    states = np.asarray(states, dtype=float)
    if times.ndim != 1 or len(times) < 2 or not np.all(np.diff(times) > 0):
        raise ValueError("times must be 2 or more increasing values")
    if states.shape != (len(times), DERIVS, NCOL) or not np.all(np.isfinite(states)):
        raise ValueError(f"states must be finite, shape ({len(times)}, {DERIVS}, {NCOL})")
    coef = np.stack([_piece(times[k + 1] - times[k], states[k], states[k + 1]) for k in range(len(times) - 1)])
    fact = np.array([math.factorial(k) for k in range(DERIVS)], dtype=float)
    last = np.zeros((1, 10, NCOL))
    last[0, :DERIVS] = states[-1] / fact[:, None]
    return PiecewisePolynomial(times, np.concatenate([coef, last]))


def circle_states(theta, center_ne, down: float, radius: float, rate: float, yaw, yaw_rate: float):
    """States (len(theta), 5, NCOL) on the circle ``center + radius [cos theta, sin theta]`` turning at ``rate`` rad/s.

    ``theta`` is the bearing of the vehicle from the centre (rad, from north
    towards east; ``rate > 0`` turns clockwise seen from above); ``yaw`` (one
    per theta) turns at the constant ``yaw_rate``.
    """
    theta = np.asarray(theta, dtype=float)
    out = np.zeros((len(theta), DERIVS, NCOL))
    c, s = np.cos(theta), np.sin(theta)
    for k in range(DERIVS):
        w = rate ** k
        # d^k/dt^k of [cos, sin](theta(t)) with theta_dot = rate: rotate by k * 90 deg, scale rate^k
        ck = [c, -s, -c, s][k % 4]
        sk = [s, c, -s, -c][k % 4]
        out[:, k, 0] = (center_ne[0] if k == 0 else 0.0) + radius * w * ck
        out[:, k, 1] = (center_ne[1] if k == 0 else 0.0) + radius * w * sk
    out[:, 0, 2] = down
    out[:, 0, 3] = yaw
    out[:, 1, 3] = yaw_rate
    return out


def within_limits(piece, t0: float, T: float, v_lim: float, a_lim: float, y_lim: float) -> bool:
    """Whether ``piece`` over ``[t0, t0 + T]`` (101 samples) keeps its speed, acceleration and yaw rate within
    ``v_lim``, ``a_lim`` and ``y_lim`` (2 % over allowed)."""
    r = piece.sample_many(t0 + np.linspace(0.0, 1.0, 101) * T)
    return bool(np.linalg.norm(r[:, 3:6], axis=1).max() <= v_lim * 1.02
                and np.linalg.norm(r[:, 6:9], axis=1).max() <= a_lim * 1.02
                and np.abs(r[:, 16]).max() <= y_lim * 1.02)


def join(t0: float, start: np.ndarray, end: np.ndarray, speed: float, acc_max: float,
         yaw_rate_max: float) -> tuple[PiecewisePolynomial, float]:
    """One piece from state ``start`` to state ``end`` (5, NCOL each), as short as the limits allow.

    The duration is the shortest on a grid whose sampled speed, acceleration
    and yaw rate stay within ``max(speed, |v| at either end)``, ``max(acc_max,
    |a| at either end)`` and ``yaw_rate_max`` (or the ends' yaw rates).
    Returns the piece (starting at ``t0``) and its duration.
    """
    dist = float(np.linalg.norm(end[0, :3] - start[0, :3]))
    v_lim = max(speed, float(np.linalg.norm(start[1, :3])), float(np.linalg.norm(end[1, :3])))
    a_lim = max(acc_max, float(np.linalg.norm(start[2, :3])), float(np.linalg.norm(end[2, :3])))
    y_lim = max(yaw_rate_max, abs(float(start[1, 3])), abs(float(end[1, 3])))
    guess = max(dist / max(v_lim, 1e-3), abs(float(end[0, 3] - start[0, 3])) / y_lim, 0.5)
    for T in guess * np.geomspace(0.6, 20.0, 40):
        pp = hermite_pieces([t0, t0 + T], np.stack([start, end]))
        if within_limits(pp, t0, T, v_lim, a_lim, y_lim):
            return pp, float(T)
    T = guess * 20.0
    return hermite_pieces([t0, t0 + T], np.stack([start, end])), float(T)
