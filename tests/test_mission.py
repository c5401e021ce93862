"""controller/mission.py: validation results, and the flight plan a mission becomes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.autopilot.mission.capability import Capability, MissionLimits
from controller.autopilot.mission.plan import plan_hold, plan_land, plan_mission, plan_takeoff
from controller.autopilot.mission.validate import MissionError, validate
from controller.autopilot.settings import FlightSettings
from controller.trajectory.min_snap import MinSnap
from controller.model.enums import ItemKind as K
from controller.transport.wire import MAX_MISSION_ITEMS, MissionItem, MissionRequest
from controller.model.enums import Result

HOME = (0.0, 0.0, 0.0)


def spiral_items(radius=3.0, period=20.0, advance=0.5, turns=1, alt=3.0, first_seq=1):
    """TAKEOFF, CHANGE_SPEED, the spiral every 1/16 turn, LAND: the shape of missions/*.waypoints."""
    w = 2 * math.pi / period
    seq = first_seq
    items = [MissionItem(K.TAKEOFF, seq, (0.0, 0.0, -alt))]
    items.append(MissionItem(K.CHANGE_SPEED, seq + 1, param=math.hypot(advance, radius * w)))
    seq += 2
    for k in range(1, int(16 * turns) + 1):
        t = k * period / 16
        pos = (advance * t, radius * math.sin(w * t), -(alt + radius - radius * math.cos(w * t)))
        items.append(MissionItem(K.SPLINE_WAYPOINT, seq, pos))
        seq += 1
    last = items[-1].pos_ned
    items.append(MissionItem(K.LAND, seq, (last[0], last[1], 0.0)))
    return items


def req(items, **kw) -> MissionRequest:
    return MissionRequest(kw.pop("mission_id", 1), tuple(items), **kw)


def reject(items, result, current=HOME, limits=MissionLimits(), **kw) -> MissionError:
    with pytest.raises(MissionError) as exc:
        validate(req(items, **kw), current, Capability.build(limits))
    assert exc.value.result == result, exc.value.text
    return exc.value


def wp(seq, n, e, alt, kind=K.WAYPOINT, param=0.0):
    return MissionItem(kind, seq, (n, e, -alt), param)


# --------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------
def test_a_spiral_mission_is_valid():
    m = validate(req(spiral_items(), mission_id=9), HOME)
    assert m.mission_id == 9 and len(m.items) == 19
    assert m.index_of(0) == 0 and m.index_of(5) == 4 and m.index_of(100) is None


def test_empty_mission_is_valid_and_clears():
    assert validate(req([]), HOME).items == ()


def test_too_many_items_is_no_space():
    items = [wp(i, 1.0 + 0.01 * i, 0, 5) for i in range(MAX_MISSION_ITEMS + 1)]
    reject(items, Result.NO_SPACE)
    validate(req(items[:MAX_MISSION_ITEMS]), HOME)  # the cap itself is fine


def test_unsupported_kind():
    e = reject([wp(0, 1, 0, 5), MissionItem(99, 1, (1, 0, -5))], Result.UNSUPPORTED)
    assert e.index == 1 and "item 1" in e.text


@pytest.mark.parametrize(
    "item",
    [
        wp(0, math.nan, 0, 5),
        wp(0, 0, math.inf, 5),
        MissionItem(K.WAYPOINT, 0, (0, 0, -5), param=math.nan),
        MissionItem(K.WAYPOINT, 0, (0, 0, -5), yaw=math.nan, has_yaw=True),
    ],
)
def test_non_finite_values_are_invalid(item):
    reject([item], Result.INVALID)


@pytest.mark.parametrize("alt", [0.0, -1.0, 301.0])
def test_altitude_must_be_above_home_and_below_the_cap(alt):
    reject([wp(0, 5, 0, alt)], Result.INVALID)
    reject([MissionItem(K.TAKEOFF, 0, (0, 0, -alt))], Result.INVALID)


def test_land_down_is_ignored():
    validate(req([wp(0, 5, 0, 5), MissionItem(K.LAND, 1, (5, 0, 0.0))]), HOME)


def test_seq_must_not_decrease():
    reject([wp(3, 1, 0, 5), wp(1, 2, 0, 5)], Result.INVALID)
    reject([wp(-1, 1, 0, 5)], Result.INVALID)
    # the adapter turns a waypoint with a hold time into WAYPOINT + LOITER_TIME with one seq
    validate(req([wp(3, 1, 0, 5), MissionItem(K.LOITER_TIME, 3, (1, 0, -5), 2.0)]), HOME)


def test_items_after_land_are_invalid():
    reject([wp(0, 1, 0, 5), MissionItem(K.LAND, 1), wp(2, 2, 0, 5)], Result.INVALID)


def test_out_of_range_from_home_is_invalid():
    reject([wp(0, 1001, 0, 5)], Result.INVALID, current=(1000, 0, -5))


def test_first_target_unreachable_from_the_vehicle_is_denied():
    e = reject([wp(0, -900, 0, 5)], Result.DENIED, current=(900, 0, -5))
    assert "unreachable" in e.text
    validate(req([wp(0, -900, 0, 5)]), (-800, 0, -5))  # the same mission from nearby is fine


def test_long_leg_and_long_path_are_invalid():
    reject([wp(0, 500, 0, 5), wp(1, -600, 0, 5)], Result.INVALID)
    many = [wp(i, 900.0 * (i % 2), 0, 5) for i in range(30)]
    reject(many, Result.INVALID)


@pytest.mark.parametrize("speed", [0.0, 16.0, math.nan])
def test_change_speed_out_of_range_is_invalid(speed):
    reject([wp(0, 1, 0, 5), MissionItem(K.CHANGE_SPEED, 1, param=speed)], Result.INVALID)


def test_change_speed_negative_means_no_change():
    validate(req([MissionItem(K.CHANGE_SPEED, 0, param=-1.0), wp(1, 1, 0, 5)]), HOME)


@pytest.mark.parametrize("hold", [-1.0, 3601.0])
def test_hold_times_out_of_range_are_invalid(hold):
    reject([MissionItem(K.LOITER_TIME, 0, (1, 0, -5), hold)], Result.INVALID)
    reject([wp(0, 1, 0, 5, param=hold)], Result.INVALID)


def test_cruise_speed_of_the_request_is_checked():
    reject([wp(0, 1, 0, 5)], Result.INVALID, cruise_speed=math.nan)
    reject([wp(0, 1, 0, 5)], Result.INVALID, cruise_speed=-1.0)


def test_no_navigation_item_is_invalid():
    reject([MissionItem(K.CHANGE_SPEED, 0, param=2.0)], Result.INVALID)


def test_limits_are_configurable():
    small = MissionLimits(max_items=3)
    with pytest.raises(MissionError) as exc:
        validate(req([wp(i, i + 1, 0, 5) for i in range(4)]), HOME, Capability.build(small))
    assert exc.value.result == Result.NO_SPACE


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
    assert p.peak_speed <= speed * 1.01 and p.peak_acc <= FlightSettings().acc_max * 1.01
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
