"""A reference shaped from a stream of targets (sticks, offboard setpoints): smooth to snap, within limits.

The Wang-Su law differentiates its reference four times, so a raw setpoint
(a step in position or velocity, a stream of points at 20 Hz) cannot be
flown as it is. :class:`Shaper` turns targets into a reference continuous up
to snap in two stages, per axis (north, east, down):

1. a **limited tracker** ``u`` that follows the target within the speed and
   acceleration limits (3-D norms): for a position target moving with a
   given velocity ``v_t`` and acceleration ``a_t``, ``u''`` is ``a_t`` plus a
   correction driving ``u'`` to ``v_t`` plus a closing speed
   ``min(v_max, sqrt(1.6 a_max e), w_t e / 2)`` along the error ``e`` (a
   critically damped loop near the target, the braking curve far from it);
   a velocity target drives ``u'`` the same way; ``|u'| <= v_max``,
   ``|u''| <= 0.9 a_max``;
2. a **critically damped filter** ``(w/(s+w))^5`` from ``u`` (position) to the
   reference, solved exactly over each step (matrix exponential, input held),
   so position .. snap are continuous. Its impulse response is positive with
   unit area, so the reference's speed and acceleration are weighted
   averages of the tracker's: within the limits, and a step (a monotone
   ramp) gives a reference with no overshoot at all.

A streamed path would lag behind the filter (its delay is ``5/w`` s), so a
position target's own velocity and acceleration are added as a lead,
``u + 5 v_t / w + 10 a_t / w^2`` (the first terms of the filter's inverse,
``(1 + s/w)^5``): a circle streamed with its velocity (or with velocities the
caller estimates from successive points) is flown within millimetres,
while a step, with no velocity of its own, keeps the monotone response.

Why this shaping (and not a min-snap leg re-planned per setpoint): it costs
two small matrix products a step whatever the setpoint rate (a min-snap
re-plan costs milliseconds each), it takes position, velocity and
acceleration targets with one state (a switch keeps it continuous), and its
bounds and the absence of overshoot follow from the filter's positive
impulse response rather than from tuning.

Yaw: a heading (its rate fed forward) or a yaw rate, through a limited
rate and a second-order critically damped filter (yaw rate and yaw
acceleration continuous).

Time: :meth:`Shaper.sample` advances to the simulated time it is asked for
(never backwards); :meth:`set_target` takes effect from the state's time.
The same targets at the same times give the same reference bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from controller.model.state import REFERENCE_SIZE
from controller.trajectory.base import Trajectory

__all__ = ["Shaper", "POSITION", "VELOCITY", "ACCELERATION"]

POSITION, VELOCITY, ACCELERATION = 0, 1, 2
_N = 5  # position .. snap


def _filter(w: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``Phi`` (5, 5), ``Gamma`` (5,) of ``(d/dt + w)^5 p = w^5 u`` over ``h`` with ``u`` held."""
    A = np.zeros((_N, _N))
    for i in range(_N - 1):
        A[i, i + 1] = 1.0
    A[_N - 1, :] = [-math.comb(5, k) * w ** (5 - k) for k in range(5)]  # w^5, 5 w^4, 10 w^3, 10 w^2, 5 w
    M = np.zeros((_N + 1, _N + 1))
    M[:_N, :_N] = A * h
    M[_N - 1, _N] = w ** 5 * h
    E = expm(M)
    return E[:_N, :_N], E[:_N, _N]


def _clip(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v


class Shaper(Trajectory):
    """A reference driven by targets (module docstring), from the reference ``ref0`` (18,) at ``t0``.

    Parameters
    ----------
    t0 : float
        s, simulated.
    ref0 : ndarray (18,)
        The reference in force: position .. snap, yaw, yaw rate and yaw
        acceleration start from it, so there is no step.
    speed_max, acc_max : float
        m/s, m/s^2: the tracker's limits (3-D norms).
    yaw_rate_max : float
        rad/s, the heading tracker's limit.
    w : float
        rad/s, the filter's bandwidth (5th order).
    w_track : float
        rad/s, the tracker's natural frequency near the target (critically damped).
    """

    def __init__(self, t0: float, ref0: np.ndarray, *, speed_max: float, acc_max: float,
                 yaw_rate_max: float = 0.8, w: float = 6.0, w_track: float = 2.0) -> None:
        ref0 = np.asarray(ref0, dtype=float)
        if not np.all(np.isfinite(ref0)):
            raise ValueError("the reference to start from is not finite")
        if not (speed_max > 0 and acc_max > 0 and yaw_rate_max > 0 and w > 0 and w_track > 0):
            raise ValueError("limits and bandwidths must be positive")
        self.speed_max, self.acc_max, self.yaw_rate_max = float(speed_max), float(acc_max), float(yaw_rate_max)
        self.w, self.w_track = float(w), float(w_track)
        self.t = float(t0)
        self.z = np.array(ref0[0:15]).reshape(_N, 3)  # the reference: position .. snap per axis
        # the tracker, its velocity: the filter's input for this state, (1 + s/w)^5 of the reference (its
        # 5th derivative taken as 0), so a moving reference goes on as it was and is then braked within the
        # tracker's limits (from the reference itself the filter would pull it back at many g)
        z, c = self.z, np.array([1.0, 5.0, 10.0, 10.0, 5.0]) / self.w ** np.arange(_N)
        self.u = c @ z
        self.du = c[:4] @ z[1:]
        self.lead = np.zeros(3)  # 5 v_t / w + 10 a_t / w^2 of a position target
        self.yz = np.array(ref0[15:18])  # yaw, rate, acceleration of the reference
        self.yu, self.ydu = float(ref0[15]), float(ref0[16])
        self.kind = np.full(3, VELOCITY)  # per axis
        self.target = np.zeros(3)
        self.target_vel = np.zeros(3)
        self.target_acc = np.zeros(3)
        self.target_t = self.t
        self.yaw_target: float | None = None
        self.yaw_rate_target = 0.0
        self._cache: dict = {}
        self._last = self._pack()

    # ------------------------------------------------------------------ targets
    def set_target(self, kind: int, target, velocity=None, acceleration=None, *, yaw: float | None = None,
                   yaw_rate: float = 0.0) -> None:
        """From now on drive the ``kind`` derivative (POSITION, VELOCITY, ACCELERATION) to ``target`` (3,).

        ``kind`` is one for all axes or three, one per axis (PX4's offboard
        allows, e.g., a horizontal position with a vertical velocity). A position target may carry its ``velocity`` and ``acceleration``
        (fed forward and used to extrapolate it until the next one); a
        velocity target its ``acceleration``. ``yaw``: a heading (rad) to
        turn to, ``yaw_rate`` then its rate fed forward; ``yaw`` None: turn
        at ``yaw_rate``. Non-finite values raise ``ValueError`` and change nothing.
        """
        target = np.asarray(target, dtype=float).reshape(3)
        vel = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=float).reshape(3)
        acc = np.zeros(3) if acceleration is None else np.asarray(acceleration, dtype=float).reshape(3)
        if not (np.all(np.isfinite(target)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(acc))):
            raise ValueError("a target must be finite")
        if yaw is not None and not math.isfinite(yaw) or not math.isfinite(yaw_rate):
            raise ValueError("a yaw target must be finite")
        kinds = np.broadcast_to(np.asarray(kind, dtype=int), (3,)).copy()
        if not np.all(np.isin(kinds, (POSITION, VELOCITY, ACCELERATION))):
            raise ValueError(f"unknown target kind {kind!r}")
        self.kind = kinds
        self.target, self.target_vel, self.target_acc, self.target_t = target, vel, acc, self.t
        if yaw is not None:
            self.yaw_target = self.yu + math.remainder(yaw - self.yu, 2.0 * math.pi)
        else:
            self.yaw_target = None
        self.yaw_rate_target = float(yaw_rate)

    # ------------------------------------------------------------------ time
    def _track(self, h: float) -> None:
        """One step of the limited tracker (stage 1), semi-implicit."""
        vmax, amax, k = self.speed_max, self.acc_max, self.w_track
        tau = self.t - self.target_t
        self.lead = np.zeros(3)
        a = np.zeros(3)
        P = self.kind == POSITION
        if P.any():
            p_t = self.target + self.target_vel * tau + 0.5 * self.target_acc * tau * tau
            v_t = self.target_vel + self.target_acc * tau
            e = np.where(P, p_t - self.u, 0.0)
            n = float(np.linalg.norm(e))
            closing = min(vmax, math.sqrt(1.6 * amax * n), 0.5 * k * n)
            v_des = _clip(np.where(P, v_t, 0.0) + (e * (closing / n) if n > 0.0 else 0.0), vmax)
            a = np.where(P, self.target_acc + (v_des - self.du) * (2.0 * k), a)
            self.lead = np.where(P, v_t * (5.0 / self.w) + self.target_acc * (10.0 / (self.w * self.w)), 0.0)
        V = self.kind == VELOCITY
        if V.any():
            v_des = _clip(np.where(V, self.target, 0.0), vmax)
            a = np.where(V, self.target_acc + (v_des - self.du) * (2.0 * k), a)
        a = np.where(self.kind == ACCELERATION, self.target, a)
        a = _clip(a, 0.9 * amax)
        self.du = _clip(self.du + a * h, vmax)
        self.u = self.u + self.du * h
        # heading: a rate (or a turn to a heading at a closing rate), limited, into the rate tracker
        if self.yaw_target is not None:
            err = math.remainder(self.yaw_target - self.yu, 2.0 * math.pi)
            rate = self.yaw_rate_target + max(-self.yaw_rate_max, min(self.yaw_rate_max, k * err))
        else:
            rate = self.yaw_rate_target
        rate = max(-self.yaw_rate_max, min(self.yaw_rate_max, rate))
        self.ydu = rate
        self.yu = self.yu + rate * h

    def _matrices(self, h: float):
        m = self._cache.get(h)
        if m is None:
            if len(self._cache) > 32:
                self._cache.clear()
            m = self._cache[h] = _filter(self.w, h)
        return m

    def _advance(self, h: float) -> None:
        self._track(h)
        Phi, Gam = self._matrices(h)
        self.z = Phi @ self.z + np.outer(Gam, self.u + self.lead)
        # yaw: (d/dt + w)^2 psi = w^2 (yu + lead), exact over h with the input held
        w = self.w
        lead = 2.0 * self.yaw_rate_target / w if self.yaw_target is not None else 0.0
        e0 = self.yz[0] - (self.yu + lead)
        c1 = self.yz[1] + w * e0
        ex = math.exp(-w * h)
        self.yz = np.array([self.yu + lead + (e0 + c1 * h) * ex, (c1 - w * (e0 + c1 * h)) * ex,
                            (w * w * (e0 + c1 * h) - 2.0 * w * c1) * ex])

    def _pack(self) -> np.ndarray:
        out = np.empty(REFERENCE_SIZE)
        out[0:15] = self.z.reshape(-1)
        out[15:18] = self.yz
        return out

    def sample(self, t: float) -> np.ndarray:
        """The reference at ``t`` (s): advanced there first (a time before the last gives the last)."""
        h = float(t) - self.t
        if h > 0.0:
            self._advance(h)
            self.t = float(t)
            self._last = self._pack()
        return self._last.copy()
