"""Minimum-snap references through waypoints, and the rest-to-rest pieces a flight is made of.

A mission's waypoints become a reference with continuous derivatives up to
snap, as differential-flatness controllers need (Section III: the desired
angular acceleration uses the snap of ``xi_d``). Between waypoints the
minimiser of ``int |x''''|^2`` that interpolates the points with clamped ends
is a degree-7 spline, C^6 at the knots; scipy's
``make_interp_spline(k=7, bc_type=clamped)`` solves exactly that problem.

Departure (one line): a plain clamped degree-7 spline stops with vel, acc,
jerk = 0 but a nonzero snap, so snap would jump where a leg meets the next one
(a hold, a climb); with ``snap_clamped=True`` (the default) one extra knot at
15 % into each end segment buys the two extra conditions snap = 0 at both ends,
which makes a whole flight C^4 at a cost of about 10 % more integrated snap.
``snap_clamped=False`` gives the exact minimum-snap spline.

The spline is converted once to piecewise-polynomial (Taylor) coefficients;
:class:`PiecewisePolynomial` samples position..snap and yaw, yaw rate, yaw
acceleration with one numba Horner kernel (1-2 us a sample from Python), as
it is sampled every control period in the hot path.

Yaw travels as a fourth spline column: the waypoints' yaw (held from the
previous one when a waypoint has none), unwrapped so it takes the short way;
the reference yaw is therefore continuous and may leave ``(-pi, pi]``.

Over 500 lines: the minimum-snap solver and the piecewise polynomial it returns (sampling,
derivatives up to snap) are one concept, as in the papers it follows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from scipy.interpolate import make_interp_spline

from controller.trajectory.base import Trajectory
from controller.model.state import (
    REF_DERIVATIVES,
    REF_POS,
    REF_VEL,
    REF_YAW,
    REF_YAW_ACC,
    REF_YAW_RATE,
    REFERENCE_SIZE,
)

__all__ = ["PiecewisePolynomial", "MinSnap", "allocate_times", "unwrap_yaw", "climb", "descent", "brake", "line"]

NCOL = 4  # north, east, down, yaw
MAX_DERIV = 4  # snap
KNOT_FRACTION = 0.15  # where the extra knot of a snap-clamped end segment sits
MIN_SEGMENT_S = 0.1  # s, the shortest segment time the allocation allows


# --------------------------------------------------------------------------
# The hot-path kernel
# --------------------------------------------------------------------------
@njit(cache=True)
def _find_piece(starts, t):
    """Index of the piece that holds ``t``: the last start <= t (0 before the first)."""
    lo = 0
    hi = starts.shape[0] - 1
    if t <= starts[0]:
        return 0
    if t >= starts[hi]:
        return hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if starts[mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def _sample_into(starts, dtab, t, out):
    """Fill ``out`` (18,) with the REF_* vector at ``t``.

    ``dtab[d, i, j, c]`` is the coefficient of ``u^j`` of the d-th derivative of
    column ``c`` on piece ``i`` (``u = t - starts[i]``). Before the first start
    the first piece is evaluated at ``u = 0``; the last piece extends forever.
    """
    i = _find_piece(starts, t)
    u = t - starts[i]
    if u < 0.0:
        u = 0.0
    K = dtab.shape[2]
    for d in range(MAX_DERIV + 1):
        for c in range(3):
            acc = 0.0
            for j in range(K - 1 - d, -1, -1):
                acc = acc * u + dtab[d, i, j, c]
            out[3 * d + c] = acc
    for d in range(3):
        acc = 0.0
        for j in range(K - 1 - d, -1, -1):
            acc = acc * u + dtab[d, i, j, 3]
        out[15 + d] = acc


@njit(cache=True)
def _sample(starts, dtab, t):
    out = np.empty(18)
    _sample_into(starts, dtab, t, out)
    return out


@njit(cache=True)
def _sample_many(starts, dtab, ts):
    out = np.empty((ts.shape[0], 18))
    for n in range(ts.shape[0]):
        _sample_into(starts, dtab, ts[n], out[n])
    return out


def _derivative_table(coef: np.ndarray) -> np.ndarray:
    """``(MAX_DERIV+1, m, K, NCOL)`` table of derivative coefficients from ascending ``coef``."""
    m, K, ncol = coef.shape
    tab = np.zeros((MAX_DERIV + 1, m, K, ncol))
    tab[0] = coef
    for d in range(1, MAX_DERIV + 1):
        prev = tab[d - 1]
        for j in range(K - 1):
            tab[d, :, j, :] = prev[:, j + 1, :] * (j + 1)
    return tab


# --------------------------------------------------------------------------
# The trajectory class
# --------------------------------------------------------------------------
class PiecewisePolynomial(Trajectory):
    """A reference made of polynomial pieces in local time, sampled by a numba kernel.

    Parameters
    ----------
    starts : (m,) array
        Start time of each piece (s, absolute, strictly increasing).
    coef : (m, K, 4) array
        ``coef[i, j, c]``: coefficient of ``(t - starts[i])^j`` for column ``c``
        (north, east, down in m; yaw in rad).

    The last piece extends forever: the builders below end every reference with
    a constant piece (at rest) or, for a landing, a constant-velocity descent.
    ``duration`` is the start of that last piece.
    """

    def __init__(self, starts, coef) -> None:
        starts = np.ascontiguousarray(starts, dtype=np.float64)
        coef = np.ascontiguousarray(coef, dtype=np.float64)
        if starts.ndim != 1 or coef.ndim != 3 or coef.shape[0] != starts.shape[0] or coef.shape[2] != NCOL:
            raise ValueError("starts (m,) and coef (m, K, 4) do not match")
        if starts.shape[0] == 0 or not np.all(np.diff(starts) > 0):
            raise ValueError("piece start times must be strictly increasing")
        if not (np.all(np.isfinite(starts)) and np.all(np.isfinite(coef))):
            raise ValueError("non-finite piece")
        self.starts = starts
        self.coef = coef
        self._dtab = _derivative_table(coef)
        self.duration = float(starts[-1])

    @property
    def t_start(self) -> float:
        return float(self.starts[0])

    def sample(self, t: float) -> np.ndarray:
        return _sample(self.starts, self._dtab, float(t))

    def sample_into(self, t: float, out: np.ndarray) -> None:
        """As :meth:`sample`, writing into a float64 array of 18."""
        _sample_into(self.starts, self._dtab, float(t), out)

    def sample_many(self, ts) -> np.ndarray:
        """``(n, 18)`` references at the times ``ts``."""
        return _sample_many(self.starts, self._dtab, np.ascontiguousarray(ts, dtype=np.float64))

    def end_value(self) -> np.ndarray:
        """The reference at the start of the last piece."""
        return self.sample(self.duration)

    @staticmethod
    def constant(t0: float, pos_ned, yaw: float = 0.0) -> "PiecewisePolynomial":
        """At rest at ``pos_ned`` (m) with heading ``yaw`` (rad) from ``t0`` on."""
        c = np.zeros((1, 1, NCOL))
        c[0, 0, :3] = pos_ned
        c[0, 0, 3] = yaw
        return PiecewisePolynomial([t0], c)

    @staticmethod
    def concat(parts: Sequence["PiecewisePolynomial"]) -> "PiecewisePolynomial":
        """Join references in time order; each part's last piece is cut where the next part starts."""
        if not parts:
            raise ValueError("nothing to join")
        K = max(p.coef.shape[1] for p in parts)
        starts, coefs = [], []
        for n, p in enumerate(parts):
            keep = len(p.starts)
            if n + 1 < len(parts):
                nxt = parts[n + 1].t_start
                if nxt < p.duration - 1e-9:
                    raise ValueError("a part starts before the previous one has ended")
                keep = int(np.searchsorted(p.starts, nxt, side="left"))
            c = np.zeros((keep, K, NCOL))
            c[:, : p.coef.shape[1], :] = p.coef[:keep]
            starts.append(p.starts[:keep])
            coefs.append(c)
        return PiecewisePolynomial(np.concatenate(starts), np.concatenate(coefs))

    def with_column(self, col: int, other: "PiecewisePolynomial") -> "PiecewisePolynomial":
        """This reference with column ``col`` (0-2 north, east, down; 3 yaw) taken from ``other`` (same start).

        The pieces are cut at the breaks of both; each piece's polynomial is
        re-expanded about its new start (a Taylor shift), so both columns are
        exactly what they were.
        """
        if abs(other.t_start - self.t_start) > 1e-9:
            raise ValueError("the two references start at different times")
        starts = np.unique(np.concatenate([self.starts, other.starts]))
        K = max(self.coef.shape[1], other.coef.shape[1])
        coef = np.zeros((len(starts), K, NCOL))
        for c in range(NCOL):
            src = other if c == col else self
            idx = np.clip(np.searchsorted(src.starts, starts, side="right") - 1, 0, None)
            k = src.coef.shape[1]
            for n, i in enumerate(idx):
                coef[n, :k, c] = _taylor_shift(src.coef[i, :, c], float(starts[n] - src.starts[i]))
        return PiecewisePolynomial(starts, coef)


def _taylor_shift(c: np.ndarray, h: float) -> np.ndarray:
    """Ascending coefficients ``c`` (K,) of ``p(u)`` as those of ``p(u + h)``."""
    K = c.shape[0]
    out = np.zeros_like(c)
    for j in range(K):
        for k in range(j, K):
            out[j] += math.comb(k, j) * c[k] * h ** (k - j)
    return out


# --------------------------------------------------------------------------
# Splines through waypoints
# --------------------------------------------------------------------------
def _spline(times, values, start, snap_clamped):
    """The degree-7 interpolating spline, clamped at both ends.

    ``start``: ``(4, NCOL)`` vel, acc, jerk, snap at the first point (zeros: at rest).
    Ends at rest (vel, acc, jerk and, when ``snap_clamped``, snap zero).
    """
    n_end = 4 if snap_clamped else 3
    left = [(d + 1, start[d]) for d in range(n_end)]
    right = [(d + 1, np.zeros(values.shape[1])) for d in range(n_end)]
    if not snap_clamped:
        return make_interp_spline(times, values, k=7, bc_type=(left, right))
    t0, t1 = times[0], times[-1]
    if len(times) == 2:
        extra = [t0 + KNOT_FRACTION * (t1 - t0), t1 - KNOT_FRACTION * (t1 - t0)]
    else:
        extra = [t0 + KNOT_FRACTION * (times[1] - t0), t1 - KNOT_FRACTION * (t1 - times[-2])]
    interior = np.sort(np.concatenate([times[1:-1], extra]))
    knots = np.concatenate([np.full(8, t0), interior, np.full(8, t1)])
    return make_interp_spline(times, values, k=7, t=knots, bc_type=(left, right))


def _to_pieces(spl) -> tuple[np.ndarray, np.ndarray]:
    """Taylor coefficients of a BSpline on each of its non-empty knot intervals."""
    bp = np.unique(spl.t[spl.k : len(spl.t) - spl.k])
    a = bp[:-1]
    k = spl.k
    coef = np.empty((len(a), k + 1, spl.c.shape[1]))
    for j in range(k + 1):
        # BSpline evaluates a knot with the interval on its right: the piece's own polynomial.
        coef[:, j, :] = spl(a, nu=j) / math.factorial(j)
    return bp, coef


def _peaks(spl, times, n_per_seg=48):
    """Per-segment peaks of |vel|, |acc| (3-D) and |yaw rate|, sampled."""
    nseg = len(times) - 1
    frac = np.linspace(0.0, 1.0, n_per_seg + 1)
    ts = (times[:-1, None] + np.diff(times)[:, None] * frac[None, :]).ravel()
    d1 = spl(ts, nu=1).reshape(nseg, n_per_seg + 1, -1)
    d2 = spl(ts, nu=2).reshape(nseg, n_per_seg + 1, -1)
    speed = np.linalg.norm(d1[..., :3], axis=2).max(axis=1)
    acc = np.linalg.norm(d2[..., :3], axis=2).max(axis=1)
    yaw_rate = np.abs(d1[..., 3]).max(axis=1)
    return speed, acc, yaw_rate


def allocate_times(
    points: np.ndarray,
    speeds: np.ndarray,
    acc_max: float,
    yaw_rate_max: float,
    start: np.ndarray,
    snap_clamped: bool,
    iterations: int = 8,
):
    """Segment durations so the spline's peaks stay within speed, acceleration and yaw-rate limits.

    The first guess is distance / speed (at least :data:`MIN_SEGMENT_S`) with an
    allowance ``speed / acc_max`` on the end segments for speeding up and
    slowing down. A segment's *ratio* is its sampled
    ``max(|v| / v_i, sqrt(|a| / a_max), |yaw_rate| / yaw_rate_max)``.

    From rest, scaling all times by ``s`` gives the same path with the n-th
    derivative divided by ``s^n``, so scaling by the largest ratio meets every
    limit exactly; a few damped per-segment rescalings (each segment by its own
    ratio) shape the allocation, and the shortest exactly-scaled candidate wins,
    so the result is never worse than the first guess scaled.
    From a moving start that scaling is not exact (the start velocity is fixed),
    so a grid of global scales is searched for the shortest that meets the limits.

    Returns ``(knot_times_from_0, spline)``.
    """
    d = np.linalg.norm(np.diff(points[:, :3], axis=0), axis=1)
    dyaw = np.abs(np.diff(points[:, 3]))
    v0 = float(np.linalg.norm(start[0, :3]))
    a0 = float(np.linalg.norm(start[1, :3]))
    # A moving start may already exceed a limit: allow it, don't chase it.
    speeds = np.array(speeds, dtype=float)
    speeds[0] = max(speeds[0], v0)
    acc_lim = max(acc_max, a0)
    yr_lim = max(yaw_rate_max, abs(float(start[0, 3])))
    T = np.maximum(np.maximum(d / speeds, dyaw / yr_lim), MIN_SEGMENT_S)
    T[0] += speeds[0] / acc_lim
    T[-1] += speeds[-1] / acc_lim

    def build(T):
        times = np.concatenate([[0.0], np.cumsum(T)])
        return times, _spline(times, points, start, snap_clamped)

    def ratios(times, spl):
        sp, ac, yr = _peaks(spl, times)
        return np.maximum(np.maximum(sp / speeds, np.sqrt(ac / acc_lim)), yr / yr_lim)

    if not np.any(start):
        best, best_total = None, math.inf
        for _ in range(iterations):
            r = ratios(*build(T))
            s = float(r.max())
            if not s > 1e-3:  # (next to) nothing moves, e.g. equal points and yaws: keep the first guess
                return build(T)
            if s * T.sum() < best_total:
                best, best_total = T * s, s * T.sum()
            if np.all(r > 0.9 * s):
                break  # every segment near its limit: nothing left to shape
            T = np.maximum(T * np.clip(r / s, 0.5, 1.0) ** 0.8, MIN_SEGMENT_S)
        return build(best)

    best, best_key = None, None
    for s in np.geomspace(0.25, 8.0, 31):
        times, spl = build(T * s)
        m = float(ratios(times, spl).max())
        key = (m > 1.0, m if m > 1.0 else s)  # feasible first, then the fastest
        if best_key is None or key < best_key:
            best, best_key = (times, spl), key
    return best


def unwrap_yaw(yaw: Sequence[float], start: float) -> np.ndarray:
    """Yaw angles made continuous from ``start``: each step is the short way round."""
    out = np.empty(len(yaw))
    prev = start
    for i, y in enumerate(yaw):
        prev = prev + math.remainder(y - prev, 2.0 * math.pi)
        out[i] = prev
    return out


class MinSnap(PiecewisePolynomial):
    """The minimum-snap reference through waypoints, starting at ``t0`` and ending at rest.

    Parameters
    ----------
    waypoints_ned : (N, 3) array
        The points to pass through, the first being where the reference starts (m, NED).
    speed : float or (N-1,) array
        Cruise speed for each segment (m/s); the peak speed of a segment stays at or below it.
    acc_max : float
        Peak acceleration (m/s^2) the time allocation allows.
    yaw : (N,) array or None
        Heading at each waypoint (rad), unwrapped from the first; None holds ``start_yaw`` throughout.
    start_yaw : float
        Heading (rad) when ``yaw`` is None.
    t0 : float
        Time of the first waypoint (s).
    start : (4, 4) array or None
        Vel, acc, jerk, snap of (north, east, down, yaw) at the first point; None: at rest.
        Used to re-plan from a moving reference without a jump in any derivative.
    snap_clamped : bool
        End (and start) with snap = 0 too, so legs join C^4 (see the module docstring).
    yaw_rate_max : float
        Peak yaw rate the allocation allows (rad/s).
    times : (N,) array or None
        Knot times to use instead of the allocation (s, relative: shifted to ``t0``).

    Per-segment speeds should change gradually: a C^6 spline cannot switch from
    one cruise speed to another at a knot and rings instead (the allocation then
    slows everything down to stay within the limits). The mission planner makes
    a speed change a stop for that reason.

    Attributes
    ----------
    knot_times : (N,) array
        When each waypoint is passed (s, absolute).
    peak_speed, peak_acc, peak_yaw_rate : float
        Sampled peaks (m/s, m/s^2, rad/s).
    spline : scipy BSpline
        The spline the pieces came from (columns north, east, down, yaw).
    """

    def __init__(
        self,
        waypoints_ned,
        speed=2.0,
        *,
        acc_max: float = 2.5,
        yaw=None,
        start_yaw: float = 0.0,
        t0: float = 0.0,
        start=None,
        snap_clamped: bool = True,
        yaw_rate_max: float = 0.8,
        times=None,
    ) -> None:
        pts = np.asarray(waypoints_ned, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise ValueError("waypoints_ned must be (N >= 2, 3)")
        if not np.all(np.isfinite(pts)):
            raise ValueError("non-finite waypoint")
        n = pts.shape[0]
        speeds = np.broadcast_to(np.asarray(speed, dtype=float), (n - 1,)).copy()
        if not (np.all(np.isfinite(speeds)) and np.all(speeds > 0)):
            raise ValueError("speeds must be positive")
        if not (acc_max > 0 and yaw_rate_max > 0):
            raise ValueError("acc_max and yaw_rate_max must be positive")
        if yaw is None:
            yaws = np.full(n, float(start_yaw))
        else:
            yaw = [float(y) for y in yaw]
            if len(yaw) != n or not all(math.isfinite(y) for y in yaw):
                raise ValueError("yaw must be N finite angles")
            yaws = unwrap_yaw(yaw, yaw[0])
        values = np.column_stack([pts, yaws])
        st = np.zeros((4, NCOL)) if start is None else np.asarray(start, dtype=float).reshape(4, NCOL)
        if not snap_clamped:
            st = st.copy()
            st[3] = 0.0
        if times is None:
            times, spl = allocate_times(values, speeds, acc_max, yaw_rate_max, st, snap_clamped)
        else:
            times = np.asarray(times, dtype=float) - float(np.asarray(times, dtype=float)[0])
            if times.shape != (n,) or not np.all(np.diff(times) > 0):
                raise ValueError("times must be N increasing values")
            spl = _spline(times, values, st, snap_clamped)
        bp, coef = _to_pieces(spl)
        bp = bp + t0
        # End at rest: a constant last piece holding the final waypoint.
        hold = np.zeros((1, coef.shape[1], NCOL))
        hold[0, 0, :] = values[-1]
        super().__init__(np.concatenate([bp[:-1], bp[-1:]]), np.concatenate([coef, hold]))
        self.spline = spl
        self.knot_times = times + t0
        sp, ac, yr = _peaks(spl, times)
        self.peak_speed = float(sp.max())
        self.peak_acc = float(ac.max())
        self.peak_yaw_rate = float(yr.max())


# --------------------------------------------------------------------------
# Vertical pieces: take-off and landing
# --------------------------------------------------------------------------
def climb(t0: float, pos_ned, down_target: float, speed: float, acc_max: float, yaw: float = 0.0) -> MinSnap:
    """Vertical rest-to-rest move from ``pos_ned`` to ``down_target`` (m), peak speed ``speed``."""
    p0 = np.asarray(pos_ned, dtype=float)
    p1 = p0.copy()
    p1[2] = down_target
    if abs(p1[2] - p0[2]) < 1e-6:
        p1[2] = p0[2] - 1e-3  # degenerate: a millimetre, so the spline exists
    return MinSnap([p0, p1], speed, acc_max=acc_max, start_yaw=yaw, t0=t0)


# Degree-7 smoothstep S(tau) with S', S'', S''' zero at 0 and 1, and its integral.
_S = np.array([0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0])  # ascending powers
_S_PEAK_SLOPE = 35.0 / 16.0  # max S'(tau), at tau = 1/2
_S_INT = np.concatenate([[0.0], _S / np.arange(1, 9)])  # int_0^tau S, degree 8
_S_INT_1 = float(np.sum(_S_INT))  # = 1/2


def descent(t0: float, pos_ned, speed: float, acc_max: float, yaw: float = 0.0) -> PiecewisePolynomial:
    """From rest at ``pos_ned``, speed up smoothly to ``speed`` (m/s) downwards, then descend forever.

    The speed follows the degree-7 smoothstep over the ramp time, so
    acceleration, jerk and snap are zero at both ends of the ramp: C^4 with the
    rest before it and the constant-velocity descent after it (which goes on
    below the ground; the autopilot ends the landing at touchdown).
    """
    if not (speed > 0 and acc_max > 0):
        raise ValueError("speed and acc_max must be positive")
    T = max(2.5, _S_PEAK_SLOPE * speed / (0.5 * acc_max))  # s; 2.5 s keeps snap near 3 m/s^4 at 0.6 m/s
    p0 = np.asarray(pos_ned, dtype=float)
    K = len(_S_INT)
    c = np.zeros((2, K, NCOL))
    c[0, 0, :3] = p0
    c[0, 0, 3] = yaw
    # down(u) = d0 + v T int_0^{u/T} S: coefficient of u^j is v T s_j / T^j
    c[0, :, 2] += speed * T * _S_INT / T ** np.arange(K)
    c[1, 0, :3] = p0
    c[1, 0, 2] += speed * T * _S_INT_1
    c[1, 0, 3] = yaw
    c[1, 1, 2] = speed
    return PiecewisePolynomial([t0, t0 + T], c)


# Degree-9 smoothstep P(tau): P' to P'''' zero at 0 and 1, a rest-to-rest move C^4 at both ends.
_P9 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0])
_P9_PEAK_SLOPE = 315.0 / 128.0  # max P'(tau), at tau = 1/2


def _scaled(c: np.ndarray, T: float) -> np.ndarray:
    """Coefficients of ``p(u / T)`` from those of ``p(tau)``."""
    return c / T ** np.arange(len(c))


def _shift(c: np.ndarray, s: float) -> np.ndarray:
    """Taylor coefficients of ``p(u + s)`` from those of ``p(u)``."""
    K = len(c)
    out = np.zeros(K)
    for j in range(K):
        for k in range(j, K):
            out[j] += c[k] * math.comb(k, j) * s ** (k - j)
    return out


def _profile(segments, t: float, K: int) -> np.ndarray:
    """The coefficients (K,) about ``t`` of a piecewise profile ``[(start, coefficients about start), ...]``."""
    start, c = segments[0]
    for a, cc in segments:
        if a <= t + 1e-12:
            start, c = a, cc
    out = np.zeros(K)
    out[: len(c)] = c
    return _shift(out, t - start)


_S_PEAK_CURVE = 7.5131884  # max |S''(tau)| of the degree-7 smoothstep
_S_PEAK_BEND = 52.5  # max |S'''(tau)|
LINE_SNAP_MAX = 20.0  # m/s^4: a line's peak snap (the laws use the reference's snap; PX4 bounds none)


def line(t0: float, p0, p1, speed: float, acc_max: float, yaw0: float = 0.0, yaw1: float | None = None,
         yaw_rate_max: float = 0.8, speed_up: float = math.inf, speed_down: float = math.inf,
         jerk_max: float = 4.0) -> PiecewisePolynomial:
    """Rest to rest along the straight line ``p0 -> p1``: speed up, cruise at ``speed``, slow down; C^4.

    The speed ramps follow the degree-7 smoothstep (acceleration, jerk and snap
    zero where they meet the cruise and the rest), each ``35/16 v / acc_max`` s
    long so the peak acceleration is ``acc_max`` (longer when the peak jerk
    would exceed ``jerk_max``, PX4's ``MPC_JERK_AUTO``); a line too short for
    a cruise is two ramps at the peak speed that fits. The speed along the line
    is lowered so its vertical part stays within ``speed_up`` / ``speed_down``
    (PX4's ``MPC_Z_V_AUTO_UP`` / ``_DN``). The heading turns ``yaw0 -> yaw1``
    (the short way) on a degree-9 smoothstep whose peak rate is
    ``yaw_rate_max``, from the start; the line lasts as long as the longer of
    the two. This is the profile of PX4's auto modes (accelerate, cruise at
    ``MPC_XY_CRUISE``, brake), where one min-snap segment would take twice as
    long at the same peak speed.
    """
    a = np.asarray(p0, dtype=float)
    b = np.asarray(p1, dtype=float)
    if not (speed > 0 and acc_max > 0 and yaw_rate_max > 0 and jerk_max > 0):
        raise ValueError("speed, acc_max, yaw_rate_max and jerk_max must be positive")
    y1 = yaw0 if yaw1 is None else yaw0 + math.remainder(float(yaw1) - yaw0, 2.0 * math.pi)
    dist = float(np.linalg.norm(b - a))
    u = (b - a) / dist if dist > 0 else np.zeros(3)
    v = speed
    if u[2] < 0:
        v = min(v, speed_up / -u[2])
    elif u[2] > 0:
        v = min(v, speed_down / u[2])
    def ramp_time(v: float) -> float:
        return max(_S_PEAK_SLOPE * v / acc_max, math.sqrt(_S_PEAK_CURVE * v / jerk_max),
                   (_S_PEAK_BEND * v / LINE_SNAP_MAX) ** (1.0 / 3.0))

    T_ramp = ramp_time(v)
    if v * T_ramp > dist:  # no room to cruise: two ramps at the peak speed that fits (acceleration, jerk, snap)
        v = min(math.sqrt(dist * acc_max / _S_PEAK_SLOPE), (dist * dist * jerk_max / _S_PEAK_CURVE) ** (1.0 / 3.0),
                (dist ** 3 * LINE_SNAP_MAX / _S_PEAK_BEND) ** 0.25)
        T_ramp = ramp_time(v)
    T_cruise = max((dist - v * T_ramp) / v, 0.0) if v > 0 else 0.0
    T_move = 2.0 * T_ramp + T_cruise if dist > 0 else 0.0
    T_yaw = _P9_PEAK_SLOPE * abs(y1 - yaw0) / yaw_rate_max
    T = max(T_move, T_yaw, MIN_SEGMENT_S)
    K = len(_P9)
    travel = [(0.0, np.zeros(1))]  # distance along the line, piecewise
    if dist > 0:
        up = v * T_ramp * _scaled(_S_INT, T_ramp)  # speeding up
        s_up = v * T_ramp / 2.0
        down = -up.copy()  # slowing down: the cruise less a mirrored ramp
        down[0] += s_up + v * T_cruise
        down[1] += v
        travel = [(0.0, up)]
        if T_cruise > 1e-9:
            travel.append((T_ramp, np.array([s_up, v])))
        travel += [(T_ramp + T_cruise, down), (T_move, np.array([dist]))]
    turn = []
    if T_yaw > 0:
        c = (y1 - yaw0) * _scaled(_P9, T_yaw)
        c[0] += yaw0
        turn.append((0.0, c))
    turn.append((T_yaw, np.array([y1])))
    knots = []
    for k in sorted({x for x, _ in travel} | {x for x, _ in turn} | {T}):
        if k <= T + 1e-12 and (not knots or k - knots[-1] > 1e-9):
            knots.append(k)
    coef = np.zeros((len(knots), K, NCOL))
    for i, k in enumerate(knots):
        coef[i, :, :3] = _profile(travel, k, K)[:, None] * u[None, :]
        coef[i, 0, :3] += a
        coef[i, :, 3] = _profile(turn, k, K)
    return PiecewisePolynomial(t0 + np.array(knots), coef)


_BRAKE_T = np.geomspace(0.2, 30.0, 60)  # s, the brake durations tried, shortest first
_BRAKE_FRAC = np.linspace(0.0, 1.0, 257)[1:-1]  # where a candidate is checked (interior: the ends are exact)
_STEP = None  # the rest-to-rest unit step on [0, 1], every column (built on first use)


def _unit_step():
    global _STEP
    if _STEP is None:
        _STEP = _spline(np.array([0.0, 1.0]), np.array([np.zeros(NCOL), np.ones(NCOL)]), np.zeros((4, NCOL)), True)
    return _STEP


def _direction(start_col: np.ndarray) -> float:
    """The way a column is heading: the sign of its first nonzero derivative (vel, acc, jerk, snap), 0 at rest."""
    for v in start_col:
        if abs(v) > 1e-9:
            return math.copysign(1.0, v)
    return 0.0


def brake(t0: float, ref: np.ndarray, acc_max: float, yaw_rate_max: float = 0.8,
          floor_d: float | None = None, climb_speed: float = 1.0) -> PiecewisePolynomial:
    """From the reference state ``ref`` (18,) at ``t0`` to rest, smoothly (C^4), never turning back on any axis.

    The piece is the snap-clamped spline from the state in force (position ..
    snap, yaw .. yaw acceleration) to rest at ``p + d``. Being linear in
    ``d``, it is ``x0(t) + d phi(t/T)`` with ``x0`` the piece that returns to
    the start and ``phi`` the rest-to-rest unit step; for each duration ``T``
    (shortest first) each column's ``d`` is the least that keeps that column
    monotone the way it is heading (plus 5 %, and at least the natural stop
    ``v |v| / 2 a``), so the piece stays in the box of where it starts and
    stops, however large the jerk and snap carried in (a hold a moment into a
    short climb). The first ``T`` whose acceleration stays within
    ``max(acc_max, |a0|)`` and yaw rate within ``max(yaw_rate_max, |r0|)`` is
    taken; when none does, the one that exceeds them least.

    ``floor_d`` (m, down; None: no floor): a reference going down that this
    brake would take under it stops vertically on its own instead, in the
    time its own speed needs rather than the whole brake's, then climbs back
    to the floor at ``climb_speed`` (m/s) if it stopped under it, the other
    columns braking as without it. A brake that stays above the floor, that
    does not go down, or whose descent cannot stop above the ground (``d``
    = 0) even on its own, is the same with or without one.
    """
    ref = np.asarray(ref, dtype=float)
    p, v = ref[REF_POS], ref[REF_VEL]
    yaw = float(ref[REF_YAW])
    start = np.zeros((4, NCOL))
    start[:, :3] = ref[REF_DERIVATIVES].reshape(4, 3)
    start[0, 3] = ref[REF_YAW_RATE]
    start[1, 3] = ref[REF_YAW_ACC]
    if not np.any(start):
        return PiecewisePolynomial.constant(t0, p, yaw)
    here = np.array([*p, yaw])
    sigma = np.array([_direction(start[:, c]) for c in range(NCOL)])
    natural = np.concatenate([v * np.abs(v), [start[0, 3] * abs(start[0, 3])]]) / (
        2.0 * np.array([acc_max, acc_max, acc_max, yaw_rate_max]))
    acc_lim = max(acc_max, float(np.linalg.norm(start[1, :3])))
    yr_lim = max(yaw_rate_max, abs(float(start[0, 3])))
    step = _unit_step()
    dphi1, ddphi1 = step(_BRAKE_FRAC, nu=1), step(_BRAKE_FRAC, nu=2)
    best, least = None, None
    for T in _BRAKE_T:
        x0 = _spline(np.array([0.0, T]), np.array([here, here]), start, True)
        ts = _BRAKE_FRAC * T
        v0, a0 = x0(ts, nu=1), x0(ts, nu=2)
        dphi, ddphi = dphi1 / T, ddphi1 / T**2
        need = np.max(-sigma * v0 / dphi, axis=0)  # least sigma * d keeping sigma * velocity >= 0
        d = sigma * np.maximum(np.maximum(need, 0.0) * 1.05, np.abs(natural))
        acc = float(np.linalg.norm(a0[:, :3] + ddphi[:, :3] * d[:3], axis=1).max())
        yr = float(np.abs(v0[:, 3] + dphi[:, 3] * d[3]).max())
        excess = max(acc / acc_lim, yr / yr_lim)
        if excess <= 1.001:
            best = (T, d)
            break
        if least is None or excess < least[0]:
            least = (excess, T, d)
    T, d = best if best is not None else least[1:]
    joint = MinSnap(
        [p, p + d[:3]], max(float(np.linalg.norm(v)), 0.5), acc_max=acc_max, yaw=[yaw, yaw + d[3]], t0=t0,
        start=start, yaw_rate_max=yaw_rate_max, times=[0.0, T],
    )
    if floor_d is None or sigma[2] <= 0.0:
        return joint
    lowest = float(joint.sample_many(t0 + np.linspace(0.0, T, 129))[:, 2].max())
    if lowest <= floor_d:
        return joint
    # Going down, the joint brake would take the reference under the floor: the vertical stops on its own
    # (its own short brake), then climbs back to the floor if under it; the rest brakes as before. A descent
    # too low to stop above the ground (d = 0) brakes as without a floor: it touches down.
    vertical = np.zeros(REFERENCE_SIZE)
    vertical[[2, 5, 8, 11, 14]] = ref[[2, 5, 8, 11, 14]]
    own = brake(t0, vertical, acc_max)
    end = own.end_value()
    if end[2] > 0.0:
        return joint
    if end[2] > floor_d:
        own = PiecewisePolynomial.concat([own, climb(own.duration, end[REF_POS], floor_d, climb_speed, acc_max)])
    level = np.array(ref, dtype=float)
    level[[5, 8, 11, 14]] = 0.0  # no vertical motion: velocity .. snap
    return brake(t0, level, acc_max, yaw_rate_max).with_column(2, own)


assert REFERENCE_SIZE == 18
