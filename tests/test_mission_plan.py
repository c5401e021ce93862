"""controller/autopilot/mission/plan.py: the flight plan (a C^4 reference) a mission becomes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.autopilot.flightplan import plan_hold, plan_land, plan_takeoff
from controller.autopilot.mission.plan import plan_mission
from controller.autopilot.mission.validate import MissionError, validate
from controller.autopilot.settings import FlightSettings
from controller.trajectory.min_snap import MinSnap
from controller.model.enums import ItemKind as K
from controller.transport.wire import MissionItem
from controller.model.enums import Result

from mission_items import HOME, req, spiral_items, wp


# --------------------------------------------------------------------------
# Flight plans
# --------------------------------------------------------------------------
def all_joins_c4(traj):
    """Left and right limits of pos..snap agree at every piece start."""
    for t in traj.starts[1:]:
        i = int(np.searchsorted(traj.starts, t))
        for d in range(5):
            left = right = 0.0
            for j in range(d, traj.coef.shape[1]):
                f = math.factorial(j) / math.factorial(j - d)
                u = t - traj.starts[i - 1]
                left = left + traj.coef[i - 1, j, :3] * f * u ** (j - d)
                if j == d:
                    right = traj.coef[i, j, :3] * f
            np.testing.assert_allclose(left, right, atol=1e-7 * (1 + np.abs(left).max()), err_msg=f"t={t} d={d}")


def test_spiral_plan_from_the_ground():
    items = spiral_items()
    m = validate(req(items), HOME)
    p = plan_mission(m, 0, 10.0, np.zeros(18), on_ground=True)
    assert p.lands and p.t_start == 10.0
    assert [e.seq for e in p.timeline] == [it.seq for it in items]
    reached = [e.t_reached for e in p.timeline]
    assert reached[-1] == math.inf and np.all(np.diff(reached[:-1]) >= 0)
    for e, it in zip(p.timeline, items):
        if it.kind == K.SPLINE_WAYPOINT:
            np.testing.assert_allclose(p.trajectory.sample(e.t_reached)[0:3], it.pos_ned, atol=1e-9)
    top = p.trajectory.sample(p.timeline[0].t_reached)
    np.testing.assert_allclose(top[0:3], [0, 0, -3], atol=1e-9)
    np.testing.assert_allclose(top[3:15], 0, atol=1e-9)  # at rest after the climb
    all_joins_c4(p.trajectory)
    speed = items[1].param
    print(f"spiral: {p.t_end - p.t_start:.1f} s, peak {p.peak_speed:.3f} m/s (cruise {speed:.3f}),"
          f" peak acc {p.peak_acc:.2f} m/s^2")
    s = FlightSettings()
    assert p.peak_speed <= max(speed, s.climb_speed, s.land_speed) * 1.01 and p.peak_acc <= s.acc_max * 1.01
    legs = p.trajectory.sample_many(np.linspace(p.timeline[0].t_reached, p.t_end, 2000))
    assert np.linalg.norm(legs[:, 3:6], axis=1).max() <= speed * 1.01  # the spiral itself at its cruise speed
    # the landing descends below the last waypoint at the land speed
    last = items[-2].pos_ned
    r = p.trajectory.sample(p.t_end + 30.0)
    np.testing.assert_allclose(r[0:2], last[0:2], atol=1e-9)
    assert r[5] == pytest.approx(FlightSettings().land_speed)


def test_loiter_holds_at_rest_for_its_time():
    items = [wp(0, 5, 0, 5), MissionItem(K.LOITER_TIME, 1, (5, 5, -5), 4.0), wp(2, 0, 5, 5)]
    m = validate(req(items), (0, 0, -5))
    ref = np.zeros(18)
    ref[0:3] = (0, 0, -5)
    p = plan_mission(m, 0, 0.0, ref, on_ground=False)
    loiter = p.timeline[1]
    assert loiter.t_done - loiter.t_reached == pytest.approx(4.0)
    for t in np.linspace(loiter.t_reached, loiter.t_done, 9):
        r = p.trajectory.sample(t)
        np.testing.assert_allclose(r[0:3], (5, 5, -5), atol=1e-9)
        np.testing.assert_allclose(r[3:15], 0, atol=1e-9)
    assert p.timeline[2].t_reached > loiter.t_done
    assert not p.lands
    np.testing.assert_allclose(p.trajectory.sample(p.t_end + 100)[0:3], (0, 5, -5), atol=1e-9)
    all_joins_c4(p.trajectory)


def test_waypoint_passes_through_unless_it_has_a_hold_time():
    ref = np.zeros(18)
    ref[0:3] = (0, 0, -5)
    through = plan_mission(validate(req([wp(0, 5, 0, 5), wp(1, 10, 0, 5)]), ref[:3]), 0, 0.0, ref, False)
    assert through.trajectory.sample(through.timeline[0].t_reached)[3] > 0.5  # moving at the knot
    stop = plan_mission(validate(req([wp(0, 5, 0, 5, param=2.0), wp(1, 10, 0, 5)]), ref[:3]), 0, 0.0, ref, False)
    e = stop.timeline[0]
    assert e.t_done - e.t_reached == pytest.approx(2.0)
    np.testing.assert_allclose(stop.trajectory.sample(e.t_reached + 1.0)[3:15], 0, atol=1e-9)


def test_change_speed_sets_the_speed_of_later_segments():
    ref = np.zeros(18)
    ref[0:3] = (0, 0, -5)
    items = [wp(0, 20, 0, 5), MissionItem(K.CHANGE_SPEED, 1, param=4.0), wp(2, 60, 0, 5), wp(3, 100, 0, 5)]
    p = plan_mission(validate(req(items, cruise_speed=1.0), ref[:3]), 0, 0.0, ref, False)
    t_change = p.timeline[1].t_reached
    assert t_change == p.timeline[0].t_reached
    before = p.trajectory.sample_many(np.linspace(0, t_change, 500))
    after = p.trajectory.sample_many(np.linspace(t_change, p.t_end, 500))
    assert np.abs(before[:, 3]).max() <= 1.0 + 1e-6
    assert 3.5 < np.abs(after[:, 3]).max() <= 4.0 + 1e-6


def test_implicit_climb_when_started_on_the_ground_without_takeoff():
    p = plan_mission(validate(req([wp(0, 5, 0, 4)]), HOME), 0, 0.0, np.zeros(18), on_ground=True)
    first = p.timeline[0].t_reached
    r = p.trajectory.sample_many(np.linspace(0.0, first, 400))
    climb_end = int(np.argmax(r[:, 2] <= -4 + 1e-9))
    assert climb_end > 0
    np.testing.assert_allclose(r[:climb_end, 0:2], 0.0, atol=1e-9)  # straight up first


def test_start_index_skips_earlier_items():
    items = spiral_items()
    m = validate(req(items), HOME)
    ref = np.zeros(18)
    ref[0:3] = (0, 0, -3)
    p = plan_mission(m, 5, 0.0, ref, on_ground=False)
    assert [e.seq for e in p.timeline] == [it.seq for it in items[5:]]


def test_start_from_a_moving_reference_is_continuous():
    m = validate(req([wp(0, 0, 10, 5)]), HOME)
    moving = MinSnap([[0, 0, -5], [10, 0, -5]], 2.0)
    t = 0.5 * moving.duration
    ref = moving.sample(t)
    p = plan_mission(m, 0, t, ref, on_ground=False)
    np.testing.assert_allclose(p.trajectory.sample(t)[:15], ref[:15], atol=1e-9)
    all_joins_c4(p.trajectory)


def test_unreachable_at_start_is_denied():
    m = validate(req([wp(0, 900, 0, 5)]), HOME)
    ref = np.zeros(18)
    ref[0:3] = (-900, 0, -5)
    with pytest.raises(MissionError) as exc:
        plan_mission(m, 0, 0.0, ref, on_ground=False)
    assert exc.value.result == Result.DENIED


def test_takeoff_hold_land_plans():
    s = FlightSettings()
    to = plan_takeoff(1.0, (0, 0, 0), 0.2, 5.0, s)
    np.testing.assert_allclose(to.trajectory.sample(to.t_end + 1)[0:3], (0, 0, -5), atol=1e-9)
    assert to.peak_speed == pytest.approx(s.climb_speed, rel=0.01)
    moving = MinSnap([[0, 0, -5], [10, 0, -5]], 2.0)
    ref = moving.sample(0.5 * moving.duration)
    h = plan_hold(3.0, ref, s)
    np.testing.assert_allclose(h.trajectory.sample(3.0)[:15], ref[:15], atol=1e-9)
    np.testing.assert_allclose(h.trajectory.sample(h.t_end + 1)[3:15], 0, atol=1e-9)
    land = plan_land(3.0, ref, s)
    assert land.lands and land.t_end == pytest.approx(h.t_end)
    assert land.trajectory.sample(land.t_end + 60)[5] == pytest.approx(s.land_speed)
    all_joins_c4(land.trajectory)
