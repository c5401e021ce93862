"""controller/trajectory/min_snap.py: waypoints in, a C^4 reference at rest at both ends out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.trajectory.min_snap import (
    LINE_SNAP_MAX,
    line,
    MinSnap,
    PiecewisePolynomial,
    brake,
    climb,
    descent,
    unwrap_yaw,
)

POINTS = np.array([[0, 0, -5], [5, 0, -5], [7, 3, -6], [7, 8, -5], [2, 8, -5.0]])


def limits(poly: PiecewisePolynomial, t: float, side: str, order: int) -> np.ndarray:
    """Derivative ``order`` of columns (n, e, d, yaw) at ``t`` from the piece on ``side``."""
    i = int(np.searchsorted(poly.starts, t, side="left"))  # the piece that starts at t
    if side == "left":
        i -= 1
    u = t - poly.starts[i]
    c = poly.coef[i]
    out = np.zeros(4)
    for j in range(order, c.shape[0]):
        out += c[j] * math.factorial(j) / math.factorial(j - order) * u ** (j - order)
    return out


def assert_joins_c4(poly: PiecewisePolynomial, upto: int = 4) -> None:
    for t in poly.starts[1:]:
        for d in range(upto + 1):
            a, b = limits(poly, t, "left", d), limits(poly, t, "right", d)
            np.testing.assert_allclose(a, b, atol=1e-8 * (1 + np.abs(a).max()), err_msg=f"t={t} d={d}")


@pytest.mark.parametrize("snap_clamped", [True, False])
def test_passes_through_the_waypoints(snap_clamped):
    m = MinSnap(POINTS, 2.0, t0=3.0, snap_clamped=snap_clamped)
    assert m.knot_times[0] == 3.0
    for t, p in zip(m.knot_times, POINTS):
        np.testing.assert_allclose(m.sample(t)[0:3], p, atol=1e-9)
    assert np.all(np.diff(m.knot_times) > 0)


def test_starts_and_ends_at_rest_up_to_snap():
    m = MinSnap(POINTS, 2.0, t0=1.0)
    for t in (m.t_start, m.knot_times[-1], m.knot_times[-1] + 100.0, m.t_start - 5.0):
        r = m.sample(t)
        np.testing.assert_allclose(r[3:15], 0.0, atol=1e-9)
    np.testing.assert_allclose(m.sample(1e6)[0:3], POINTS[-1], atol=1e-9)
    np.testing.assert_allclose(m.sample(-1e6)[0:3], POINTS[0], atol=1e-9)


def test_exact_min_snap_has_less_snap_than_the_snap_clamped_one():
    """Plain clamped k=7 is the minimiser of int |snap|^2; the snap-clamped variant costs a little more."""
    ts = np.linspace(0.0, 1.0, 4001)
    pure = MinSnap(POINTS, 2.0, snap_clamped=False)
    knots = pure.knot_times
    from controller.trajectory.min_snap import _spline

    values = np.column_stack([POINTS, np.zeros(len(POINTS))])
    clamped = _spline(knots, values, np.zeros((4, 4)), True)  # same times: only the end conditions differ
    tt = knots[0] + ts * (knots[-1] - knots[0])
    j_pure = np.trapezoid(np.sum(pure.spline(tt, nu=4)[:, :3] ** 2, axis=1), tt)
    j_clamped = np.trapezoid(np.sum(clamped(tt, nu=4)[:, :3] ** 2, axis=1), tt)
    assert j_pure < j_clamped < 1.3 * j_pure
    # and the pure one ends with vel = acc = jerk = 0 but snap != 0
    end = pure.spline(knots[-1], nu=4)
    assert np.linalg.norm(end[:3]) > 0.1
    for nu in (1, 2, 3):
        np.testing.assert_allclose(pure.spline(knots[-1], nu=nu), 0.0, atol=1e-9)
        np.testing.assert_allclose(clamped(knots[-1], nu=nu), 0.0, atol=1e-9)
    np.testing.assert_allclose(clamped(knots[-1], nu=4), 0.0, atol=1e-9)


@pytest.mark.parametrize("snap_clamped", [True, False])
def test_derivatives_continuous_across_knots(snap_clamped):
    m = MinSnap(POINTS, 2.0, yaw=[0, 1, 2, 1, 0], snap_clamped=snap_clamped)
    # every join inside the spline is C^6; the join with the final hold C^3 (C^4 when snap-clamped)
    inner = PiecewisePolynomial(m.starts[:-1], m.coef[:-1])
    for t in inner.starts[1:]:
        for d in range(7):
            a, b = limits(m, t, "left", d), limits(m, t, "right", d)
            np.testing.assert_allclose(a, b, atol=1e-7 * (1 + np.abs(a).max()), err_msg=f"t={t} d={d}")
    assert_joins_c4(m, 4 if snap_clamped else 3)
    if not snap_clamped:
        t = m.starts[-1]
        assert np.abs(limits(m, t, "left", 4)[:3] - limits(m, t, "right", 4)[:3]).max() > 0.01


@pytest.mark.parametrize("snap_clamped", [True, False])
def test_numba_kernel_equals_scipy(snap_clamped):
    m = MinSnap(POINTS, 2.0, yaw=[0, 1, 2, 1, 0], t0=12.5, snap_clamped=snap_clamped)
    ts = np.linspace(m.t_start, m.knot_times[-1], 3001)[:-1]
    got = m.sample_many(ts)
    for d in range(5):
        want = m.spline(ts - m.t_start, nu=d)
        scale = 1.0 + np.abs(want).max()
        np.testing.assert_allclose(got[:, 3 * d : 3 * d + 3], want[:, :3], atol=1e-10 * scale, rtol=0)
        if d < 3:
            np.testing.assert_allclose(got[:, 15 + d], want[:, 3], atol=1e-10 * scale, rtol=0)
    # one sample and many agree bit for bit
    for t in ts[::97]:
        assert np.array_equal(m.sample(t), m.sample_many([t])[0])


def test_peaks_stay_within_the_limits():
    rng = np.random.default_rng(3)
    for trial in range(5):
        pts = np.cumsum(rng.uniform(-8, 8, size=(8, 3)), axis=0)
        pts[:, 2] = -np.abs(pts[:, 2]) - 2
        speed, acc = rng.uniform(1.0, 4.0), rng.uniform(1.5, 3.0)
        m = MinSnap(pts, speed, acc_max=acc)
        r = m.sample_many(np.linspace(m.t_start, m.duration, 20001))
        vmax = np.linalg.norm(r[:, 3:6], axis=1).max()
        amax = np.linalg.norm(r[:, 6:9], axis=1).max()
        print(f"trial {trial}: v {vmax:.2f}/{speed:.2f} m/s, a {amax:.2f}/{acc:.2f} m/s^2, {m.duration:.1f} s")
        assert vmax <= speed * 1.005 and amax <= acc * 1.01
        assert vmax >= 0.6 * speed or amax >= 0.9 * acc  # not needlessly slow
        assert abs(vmax - m.peak_speed) < 0.01 * speed


def test_a_long_straight_leg_cruises_near_the_speed():
    m = MinSnap([[0, 0, -5], [50, 0, -5]], 2.0, acc_max=2.5)
    r = m.sample_many(np.linspace(m.t_start, m.duration, 5001))
    assert 1.99 <= np.abs(r[:, 3]).max() <= 2.0 + 1e-6
    assert np.abs(r[:, 6:9]).max() <= 2.5
    assert m.duration < 2.5 * 50 / 2.0  # degree-7 rest-to-rest: peak 35/16 of the mean speed


def test_speed_per_segment():
    pts = [[0, 0, -5], [20, 0, -5], [40, 0, -5], [60, 0, -5]]
    m = MinSnap(pts, [1.0, 1.0, 3.0], acc_max=2.5)
    k = m.knot_times
    for seg, v in enumerate([1.0, 1.0, 3.0]):
        r = m.sample_many(np.linspace(k[seg], k[seg + 1], 2000))
        assert np.abs(r[:, 3:6]).max() <= v * 1.005


def test_yaw_takes_the_short_way_and_is_smooth():
    np.testing.assert_allclose(unwrap_yaw([3.0, -3.0], 0.0), [3.0, 2 * math.pi - 3.0])
    m = MinSnap([[0, 0, -5], [5, 0, -5], [5, 5, -5]], 2.0, yaw=[0.0, 3.0, -3.0], yaw_rate_max=0.8)
    assert m.sample(m.duration)[15] == pytest.approx(2 * math.pi - 3.0, abs=1e-9)
    r = m.sample_many(np.linspace(m.t_start, m.duration, 5001))
    assert np.abs(r[:, 16]).max() <= 0.8 * 1.005
    np.testing.assert_allclose(r[0, 16:18], 0.0, atol=1e-9)
    np.testing.assert_allclose(r[-1, 16:18], 0.0, atol=1e-9)


def test_climb_is_vertical_and_at_rest_at_both_ends():
    c = climb(2.0, [1.0, -2.0, 0.0], -5.0, 1.0, 2.5, yaw=0.3)
    r = c.sample_many(np.linspace(c.t_start, c.duration, 4001))
    np.testing.assert_allclose(r[:, 0:2], [[1.0, -2.0]] * len(r), atol=1e-12)
    np.testing.assert_allclose(r[-1, 0:3], [1.0, -2.0, -5.0], atol=1e-9)
    np.testing.assert_allclose(r[[0, -1], 3:15], 0.0, atol=1e-9)
    assert np.abs(r[:, 5]).max() == pytest.approx(1.0, rel=0.01)
    assert np.all(np.diff(r[:, 2]) <= 1e-12)  # monotone: no overshoot
    np.testing.assert_allclose(r[:, 15], 0.3, atol=1e-12)


def test_descent_speeds_up_smoothly_then_descends_forever():
    d = descent(5.0, [1.0, 2.0, -3.0], 0.6, 2.5, yaw=1.0)
    assert_joins_c4(d)
    r0, r1 = d.sample(5.0), d.sample(d.duration + 10.0)
    np.testing.assert_allclose(r0[3:15], 0.0, atol=1e-12)
    assert r1[5] == pytest.approx(0.6) and np.all(r1[6:15] == 0.0)
    assert r1[2] > 0.0  # keeps going below the ground until the autopilot sees touchdown
    r = d.sample_many(np.linspace(5.0, d.duration, 2001))
    assert np.abs(r[:, 8]).max() <= 2.5 and np.abs(r[:, 14]).max() < 5.0


def test_brake_continues_the_reference_then_stops():
    m = MinSnap(POINTS, 2.0)
    t = 0.5 * (m.knot_times[1] + m.knot_times[2])
    ref = m.sample(t)
    assert np.linalg.norm(ref[3:6]) > 1.0
    b = brake(t, ref, 2.5)
    np.testing.assert_allclose(b.sample(t)[:15], ref[:15], atol=1e-9)
    np.testing.assert_allclose(b.sample(t)[16:18], ref[16:18], atol=1e-9)
    end = b.sample(b.duration + 1.0)
    np.testing.assert_allclose(end[3:15], 0.0, atol=1e-9)
    r = b.sample_many(np.linspace(t, b.duration, 3001))
    assert np.linalg.norm(r[:, 6:9], axis=1).max() <= 2.5 * 1.05
    v0 = ref[3:6] / np.linalg.norm(ref[3:6])
    assert np.all(r[:, 3:6] @ v0 > -0.05)  # it does not come back
    at_rest = brake(3.0, PiecewisePolynomial.constant(0.0, [1, 2, -3], 0.5).sample(3.0), 2.5)
    np.testing.assert_allclose(at_rest.sample(7.0)[0:3], [1, 2, -3])


def _sliding_down() -> np.ndarray:
    """A stick reference 0.22 m up, 4.6 m/s sideways and 0.6 m/s down (POSCTL a moment before a stick loss)."""
    ref = np.zeros(18)
    ref[0:3] = [-3.5, 14.6, -0.22]
    ref[3:6] = [-1.95, 4.19, 0.6]
    return ref


def test_a_brake_going_down_stops_on_its_own_and_no_lower_than_its_floor():
    ref = _sliding_down()
    joint = brake(17.5, ref, 3.0)
    floored = brake(17.5, ref, 3.0, floor_d=-1.0, climb_speed=1.5)
    ts = np.linspace(17.5, 17.5 + 12.0, 4001)
    r, r0 = floored.sample_many(ts), joint.sample_many(ts)
    assert r0[:, 2].max() > 0.5  # without the floor the reference goes 0.5 m and more under the ground
    assert r[:, 2].max() < -0.05  # with it, it stops above the ground ...
    np.testing.assert_allclose(floored.end_value()[0:3], [*joint.end_value()[0:2], -1.0], atol=1e-9)  # ... at 1 m
    np.testing.assert_allclose(floored.sample(17.5)[:15], ref[:15], atol=1e-9)
    np.testing.assert_allclose(floored.end_value()[3:15], 0.0, atol=1e-9)
    level = ref.copy()
    level[[5, 8, 11, 14]] = 0.0
    np.testing.assert_allclose(r[:, [0, 1, 3, 4, 6, 7, 15]], brake(17.5, level, 3.0).sample_many(ts)[:, [0, 1, 3, 4, 6, 7, 15]],
                               atol=1e-9)  # the horizontal brakes as it would without a vertical motion
    assert_joins_c4(floored)
    assert np.abs(r[:, 8]).max() <= 3.0 * 1.01


def test_a_brake_that_stays_above_its_floor_is_the_same_with_or_without_one():
    ts = np.linspace(0.0, 10.0, 500)
    high = _sliding_down()
    high[2] = -10.0
    climbing = _sliding_down()
    climbing[5] = -0.6
    too_low = _sliding_down()  # 5 cm up at 0.7 m/s down: it cannot stop above the ground, it touches down
    too_low[2], too_low[5] = -0.05, 0.7
    for ref in (high, climbing, too_low):
        np.testing.assert_array_equal(brake(0.0, ref, 3.0, floor_d=-1.0).sample_many(ts),
                                      brake(0.0, ref, 3.0).sample_many(ts))


def test_with_column_takes_one_column_and_keeps_the_others_exactly():
    a = MinSnap(POINTS, 2.0)
    b = climb(0.0, [0, 0, -5], -9.0, 1.0, 2.5)
    m = a.with_column(2, b)
    ts = np.linspace(-1.0, max(a.duration, b.duration) + 2.0, 777)
    ra, rb, rm = a.sample_many(ts), b.sample_many(ts), m.sample_many(ts)
    np.testing.assert_allclose(rm[:, [2, 5, 8, 11, 14]], rb[:, [2, 5, 8, 11, 14]], atol=1e-8)
    keep = [i for i in range(18) if i not in (2, 5, 8, 11, 14)]
    np.testing.assert_allclose(rm[:, keep], ra[:, keep], atol=1e-8)
    with pytest.raises(ValueError):
        a.with_column(2, climb(1.0, [0, 0, -5], -9.0, 1.0, 2.5))


def test_concat_joins_in_time_order():
    a = climb(0.0, [0, 0, 0], -5.0, 1.0, 2.5)
    b = MinSnap([[0, 0, -5], [5, 0, -5]], 2.0, t0=a.duration + 2.0)  # 2 s of hold in between
    j = PiecewisePolynomial.concat([a, b])
    assert_joins_c4(j)
    np.testing.assert_allclose(j.sample(a.duration + 1.0)[0:3], [0, 0, -5], atol=1e-9)
    np.testing.assert_allclose(j.sample(b.knot_times[-1] + 5)[0:3], [5, 0, -5], atol=1e-9)
    with pytest.raises(ValueError):
        PiecewisePolynomial.concat([b, a])


def test_bad_input_is_refused():
    with pytest.raises(ValueError):
        MinSnap([[0, 0, -5]], 2.0)
    with pytest.raises(ValueError):
        MinSnap([[0, 0, -5], [math.nan, 0, -5]], 2.0)
    with pytest.raises(ValueError):
        MinSnap(POINTS, 0.0)
    with pytest.raises(ValueError):
        PiecewisePolynomial([0.0, 0.0], np.zeros((2, 1, 4)))


@pytest.mark.parametrize("p1, yaw1", [((0.0, -190.0, -20.0), None), ((3.0, 0.0, 0.0), 2.0), ((0.0, 0.0, -10.0), 0.0),
                                      ((0.0, 0.0, 20.0), -3.0), ((0.2, 0.0, 0.0), None), ((0.0, 0.0, 0.0), 1.5),
                                      ((0.0, 0.0, 1e-3), None)])
def test_line_speeds_up_cruises_and_stops_within_every_limit(p1, yaw1):
    v, acc, jerk, up, down, yr = 5.0, 3.0, 4.0, 3.0, 1.0, 0.8
    L = line(1.0, (0.0, 0.0, 0.0), p1, v, acc, 0.5, yaw1, yr, speed_up=up, speed_down=down, jerk_max=jerk)
    assert_joins_c4(L)
    r = L.sample_many(np.linspace(1.0, L.duration + 1.0, 20001))
    np.testing.assert_allclose(r[0, 3:15], 0.0, atol=1e-12)
    np.testing.assert_allclose(r[-1, 3:15], 0.0, atol=1e-12)
    np.testing.assert_allclose(r[-1, 0:3], p1, atol=1e-9)
    assert r[-1, 15] == pytest.approx(0.5 if yaw1 is None else 0.5 + math.remainder(yaw1 - 0.5, 2 * math.pi))
    assert np.linalg.norm(r[:, 3:6], axis=1).max() <= v * 1.001
    assert np.linalg.norm(r[:, 6:9], axis=1).max() <= acc * 1.001
    assert np.linalg.norm(r[:, 9:12], axis=1).max() <= jerk * 1.001
    assert np.linalg.norm(r[:, 12:15], axis=1).max() <= LINE_SNAP_MAX * 1.001
    assert -r[:, 5].min() <= up * 1.001 and r[:, 5].max() <= down * 1.001
    assert np.abs(r[:, 16]).max() <= yr * 1.001
    u = np.asarray(p1, dtype=float)
    if np.linalg.norm(u) > 0:  # on the segment, never back
        along = r[:, 0:3] @ u / np.linalg.norm(u)
        assert np.all(np.diff(along) >= -1e-12) and np.allclose(np.cross(r[:, 0:3], u), 0.0, atol=1e-9)


def test_a_long_line_cruises_at_its_speed_for_most_of_the_way():
    L = line(0.0, (0.0, 0.0, -5.0), (0.0, -190.0, -5.0), 5.0, 3.0)
    assert L.duration < 190.0 / 5.0 + 5.0  # a single min-snap segment at the same peak speed takes 90 s
    assert L.sample(L.duration / 2)[4] == pytest.approx(-5.0)


def test_brake_never_turns_back_or_swings_out_whatever_the_jerk_and_snap():
    """A hold a moment into a short climb: large jerk and snap carried in (once a 30 s, 490 m dive)."""
    ref = np.zeros(18)
    ref[0:15] = [0, 0, -2.16579913, 0, 0, -0.85413273, 0, 0, -2.82601189, 0, 0, -2.6091607, 0, 0, 18.58174721]
    b = brake(0.74, ref, 3.0, 0.8)
    r = b.sample_many(np.linspace(0.74, b.duration, 2001))
    assert np.all(np.diff(r[:, 2]) <= 1e-12)  # climbing, it only climbs until it stops
    assert r[:, 2].max() <= ref[2] + 1e-9 and r[:, 2].min() > ref[2] - 2.0
    assert b.duration - 0.74 < 5.0
