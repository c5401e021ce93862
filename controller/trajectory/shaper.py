"""A reference shaped from a stream of targets (sticks, offboard setpoints): smooth to snap, within limits.

The Wang-Su law differentiates its reference four times, so a raw setpoint
(a step in position or velocity) cannot be flown as it is. :class:`Shaper`
turns targets into a reference continuous up to snap in two stages per axis:

1. a *slew limit* moves the filter's input towards the target no faster than
   a bound (position targets: the speed limit; velocity targets: the
   acceleration limit; acceleration targets: a jerk limit), so the input is
   continuous and monotone between two targets;
2. a *critically damped linear filter* of the order that makes snap
   continuous: ``(w/(s+w))^5`` on position, ``(w/(s+w))^4`` on velocity
   (position its integral), ``(w/(s+w))^3`` on acceleration, solved exactly
   over each step (zero-order hold of the slewed input, matrix exponential).

Why this shaping (and not a min-snap leg re-planned per setpoint): its cost
is a 5x5 matrix product per step whatever the setpoint rate (a min-snap
re-plan costs milliseconds each), it takes position, velocity and
acceleration targets with one state, switching between them keeps the state
continuous, and its impulse response is non-negative with unit area, so the
output is a weighted average of the past input: a monotone input (a
slew-limited step) gives a monotone output with **no overshoot at all**, and
the output's speed (or acceleration) never exceeds the slew bound.

Yaw: a yaw target (or a yaw-rate target) through a second-order critically
damped filter on the rate, so yaw rate and yaw acceleration are continuous.

Time: :meth:`Shaper.sample` advances the filter to the simulated time it is
asked for (never backwards), holding the slewed input over the interval; the
owner calls :meth:`set_target` when a new target arrives. The same sequence
of targets at the same times gives the same reference bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from controller.model.state import REFERENCE_SIZE
from controller.trajectory.base import Trajectory

__all__ = ["Shaper", "POSITION", "VELOCITY", "ACCELERATION"]

POSITION, VELOCITY, ACCELERATION = 0, 1, 2
_ORDER = {POSITION: 5, VELOCITY: 4, ACCELERATION: 3}
_STATES = 5  # position, velocity, acceleration, jerk, snap


def _chain(kind: int, w: float) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (5, 5), ``B`` (5,) of one axis: the filter ``(w/(s+w))^n`` acting on the derivative ``kind``."""
    n = _ORDER[kind]
    A = np.zeros((_STATES, _STATES))
    for i in range(_STATES - 1):
        A[i, i + 1] = 1.0
    B = np.zeros(_STATES)
    # s^n + C(n,1) w s^(n-1) + ... + w^n acting on x_kind: the last row closes the chain on states kind..4
    for k in range(n):
        A[_STATES - 1, kind + k] = -math.comb(n, k) * w ** (n - k)
    B[_STATES - 1] = w ** n
    return A, B


def _discrete(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    M = np.zeros((_STATES + 1, _STATES + 1))
    M[:_STATES, :_STATES] = A * h
    M[:_STATES, _STATES] = B * h
    E = expm(M)
    return E[:_STATES, :_STATES], E[:_STATES, _STATES]


class Shaper(Trajectory):
    """A reference driven by targets (module docstring), starting from the reference ``ref0`` (18,) at ``t0``.

    Parameters
    ----------
    t0 : float
        s, simulated.
    ref0 : ndarray (18,)
        The reference in force: the filter starts from its position .. snap
        and yaw, yaw rate, yaw acceleration, so there is no step.
    speed_max, acc_max : float
        m/s, m/s^2: the slew bounds of position and velocity targets (3-D).
    w_pos, w_vel, w_acc, w_yaw : float
        rad/s, the filters' bandwidths; ``w_pos`` is lowered, if needed, so that
        a position step at ``speed_max`` stays within ``acc_max``.
    yaw_rate_max : float
        rad/s, the slew bound of a yaw target.
    """

    def __init__(self, t0: float, ref0: np.ndarray, *, speed_max: float, acc_max: float,
                 w_pos: float = 2.0, w_vel: float = 4.0, w_acc: float = 6.0, w_yaw: float = 4.0,
                 yaw_rate_max: float = 0.8) -> None:
        ref0 = np.asarray(ref0, dtype=float)
        if not np.all(np.isfinite(ref0)):
            raise ValueError("the reference to start from is not finite")
        self.speed_max = float(speed_max)
        self.acc_max = float(acc_max)
        self.yaw_rate_max = float(yaw_rate_max)
        # the velocity response of (w/(s+w))^5 to a velocity step v peaks at 0.195 v w in acceleration
        self.w = {POSITION: min(w_pos, acc_max / (0.195 * max(speed_max, 1e-6))), VELOCITY: w_vel,
                  ACCELERATION: w_acc}
        self.t = float(t0)
        self.z = np.zeros((_STATES, 3))  # per axis (north, east, down): position .. snap
        for d in range(_STATES):
            self.z[d] = ref0[3 * d:3 * d + 3]
        self.yaw = np.array([ref0[15], ref0[16], ref0[17]])
        self.kind = VELOCITY
        self.target = np.zeros(3)  # the target in the units of `kind`
        self.u = np.zeros(3)  # the slewed filter input
        self.yaw_target: float | None = None  # a heading, or None: follow yaw_rate_target
        self.yaw_rate_target = 0.0
        self._yu = 0.0  # the yaw filter's (rate) input
        self._cache: dict = {}
        self.set_target(VELOCITY, np.zeros(3))
        self._last = self._pack()

    # ------------------------------------------------------------------ targets
    def set_target(self, kind: int, target, yaw: float | None = None, yaw_rate: float = 0.0) -> None:
        """From now on, drive the ``kind`` derivative (POSITION, VELOCITY, ACCELERATION) to ``target`` (3,).

        ``yaw`` a heading (rad) to turn to, or None to turn at ``yaw_rate`` (rad/s).
        Switching ``kind`` keeps the state: the input restarts from the state's own value.
        """
        target = np.asarray(target, dtype=float).reshape(3)
        if not np.all(np.isfinite(target)):
            raise ValueError("a target must be finite")
        if kind != self.kind:
            self.kind = kind
            self.u = self.z[kind].copy()
        self.target = target.copy()
        if yaw is not None:
            if not math.isfinite(yaw):
                raise ValueError("a yaw target must be finite")
            self.yaw_target = self.yaw[0] + math.remainder(yaw - self.yaw[0], 2.0 * math.pi)
        else:
            self.yaw_target = None
            self.yaw_rate_target = float(yaw_rate) if math.isfinite(yaw_rate) else 0.0

    # ------------------------------------------------------------------ time
    def _matrices(self, kind: int, h: float):
        key = (kind, h)
        m = self._cache.get(key)
        if m is None:
            if len(self._cache) > 64:
                self._cache.clear()
            A, B = _chain(kind, self.w[kind])
            m = self._cache[key] = _discrete(A, B, h)
        return m

    def _slew(self, h: float) -> None:
        bound = (self.speed_max, self.acc_max, 4.0 * self.acc_max)[self.kind] * h
        step = self.target - self.u
        n = float(np.linalg.norm(step))
        self.u = self.target.copy() if n <= bound else self.u + step * (bound / n)

    def _advance(self, h: float) -> None:
        self._slew(h)
        Phi, Gam = self._matrices(self.kind, h)
        self.z = Phi @ self.z + np.outer(Gam, self.u)
        # yaw: a rate input through (w/(s+w))^2 on the rate
        if self.yaw_target is not None:
            err = math.remainder(self.yaw_target - self.yaw[0], 2.0 * math.pi)
            rate_in = max(-self.yaw_rate_max, min(self.yaw_rate_max, 1.5 * err))  # turn, slowing near the heading
        else:
            rate_in = self.yaw_rate_target
        w = self.w_yaw_rate
        e = math.exp(-w * h)
        psi, r, ra = self.yaw
        # exact ZOH solution of r'' + 2 w r' + w^2 r = w^2 rate_in, with psi' = r
        d0, d1 = r - rate_in, ra
        c1 = d1 + w * d0
        r_new = rate_in + (d0 + c1 * h) * e
        ra_new = (c1 - w * (d0 + c1 * h)) * e
        psi_new = psi + rate_in * h + (d0 / w + c1 / (w * w)) - (d0 / w + c1 / (w * w) + c1 * h / w) * e
        self.yaw = np.array([psi_new, r_new, ra_new])

    w_yaw_rate = 4.0  # rad/s, the yaw-rate filter's bandwidth

    def _pack(self) -> np.ndarray:
        out = np.empty(REFERENCE_SIZE)
        out[0:15] = self.z.reshape(-1)
        out[15:18] = self.yaw
        return out

    def sample(self, t: float) -> np.ndarray:
        """The reference at ``t`` (s): the filter is advanced there first (a time before the last is the last)."""
        h = float(t) - self.t
        if h > 0.0:
            self._advance(h)
            self.t = float(t)
            self._last = self._pack()
        return self._last.copy()
