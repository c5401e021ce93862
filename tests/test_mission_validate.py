"""controller/autopilot/mission/validate.py: a mission checked whole, with the result to answer."""

from __future__ import annotations

import math

import pytest

from controller.autopilot.mission.capability import Capability, MissionLimits
from controller.autopilot.mission.validate import MissionError, validate
from controller.model.enums import ItemKind as K
from controller.transport.wire import MAX_MISSION_ITEMS, MissionItem
from controller.model.enums import Result

from mission_items import HOME, req, spiral_items, wp


def reject(items, result, current=HOME, limits=MissionLimits(), **kw) -> MissionError:
    with pytest.raises(MissionError) as exc:
        validate(req(items, **kw), current, Capability.build(limits))
    assert exc.value.result == result, exc.value.text
    return exc.value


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
