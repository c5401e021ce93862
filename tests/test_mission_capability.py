"""controller/autopilot/mission/capability.py: the one table of what the vehicle flies."""

from __future__ import annotations

import math

import pytest

from controller.autopilot.mission.capability import CAPABILITY, Capability, Frame, MissionLimits, ParamRange
from controller.autopilot.mission.validate import MissionError, validate
from controller.model.enums import ItemKind, Result
from controller.transport.wire import MAX_MISSION_ITEMS, MissionItem, MissionRequest

NOT_POSITIONAL = {ItemKind.CHANGE_SPEED, ItemKind.DELAY, ItemKind.JUMP, ItemKind.RETURN, ItemKind.IGNORED}


def test_every_flown_kind_has_a_spec_and_nothing_else_is_claimed():
    assert set(CAPABILITY.items) == set(ItemKind)
    for kind, spec in CAPABILITY.items.items():
        assert spec.kind == kind and spec.doc
        assert spec.positional == (kind not in NOT_POSITIONAL), kind
    assert CAPABILITY.spec(99) is None
    assert CAPABILITY.limits.max_items <= MAX_MISSION_ITEMS


@pytest.mark.parametrize("value, ok", [
    (0.0, True), (3600.0, True), (-0.1, False), (3600.1, False), (math.nan, False), (math.inf, False), (True, False),
])
def test_a_range_accepts_its_values_only(value, ok):
    assert ParamRange("hold time", "s", 0.0, 3600.0).accepts(value) is ok


def test_nan_extra_values_open_ends_and_integers():
    speed = CAPABILITY.items[ItemKind.CHANGE_SPEED].params[1]
    assert speed.accepts(-1.0) and speed.accepts(-2.0) and not speed.accepts(-3.0)
    assert not speed.accepts(0.0) and speed.accepts(15.0) and not speed.accepts(15.5)
    kind = CAPABILITY.items[ItemKind.CHANGE_SPEED].params[0]
    assert kind.accepts(1.0) and not kind.accepts(0.5) and not kind.accepts(2.0)
    yaw = CAPABILITY.items[ItemKind.WAYPOINT].params[3]
    assert yaw.accepts(math.nan) and yaw.accepts(-360.0) and not yaw.accepts(361.0)
    assert "NaN: default" in yaw.describe()


def test_bad_param_names_the_first_parameter_out_of_range():
    wp = CAPABILITY.items[ItemKind.WAYPOINT]
    assert wp.bad_param((1.0, 0.0, 0.0, math.nan)) == 0
    assert wp.bad_param((-1.0, 0.0, 0.0, 400.0)) == 1
    assert wp.bad_param((1.0, 99.0, 99.0, 400.0)) == 4  # accept/pass radius are not used: any value


def test_frames_say_where_a_position_is_measured():
    assert CAPABILITY.items[ItemKind.WAYPOINT].frames == {Frame.LOCAL_NED, Frame.GLOBAL_RELATIVE, Frame.GLOBAL_AMSL}
    assert Frame.NONE in CAPABILITY.items[ItemKind.CHANGE_SPEED].frames
    assert CAPABILITY.items[ItemKind.TAKEOFF].here_ok and not CAPABILITY.items[ItemKind.WAYPOINT].here_ok
    assert not CAPABILITY.items[ItemKind.LAND].altitude_needed


def test_the_planner_judges_by_the_same_table():
    """The validator refuses exactly what the table refuses, with the table's own limits."""
    small = Capability.build(MissionLimits(max_hold_s=10.0, max_speed=3.0))
    assert small.items[ItemKind.LOITER_TIME].params[0].hi == 10.0
    loiter = MissionRequest(1, (MissionItem(ItemKind.LOITER_TIME, 0, (1.0, 0.0, -5.0), 20.0),))
    validate(loiter, (0.0, 0.0, 0.0))  # fine for the vehicle's own table
    with pytest.raises(MissionError) as exc:
        validate(loiter, (0.0, 0.0, 0.0), small)
    assert exc.value.result == Result.INVALID and "loiter time in [0, 10] s" in exc.value.text
    fast = MissionRequest(1, (MissionItem(ItemKind.CHANGE_SPEED, 0, param=5.0),
                              MissionItem(ItemKind.WAYPOINT, 1, (1.0, 0.0, -5.0))))
    with pytest.raises(MissionError):
        validate(fast, (0.0, 0.0, 0.0), small)


def test_a_signed_radius_takes_either_sign_but_not_nearly_zero():
    radius = CAPABILITY.items[ItemKind.LOITER_TURNS].params[2]
    assert radius.accepts(-7.5) and radius.accepts(1.0) and radius.accepts(-1000.0)
    assert not radius.accepts(0.0) and not radius.accepts(-0.5) and not radius.accepts(1000.5)
    assert "|radius| >= 1" in radius.describe()
    turns = MissionRequest(1, (MissionItem(ItemKind.LOITER_TURNS, 0, (5.0, 0.0, -5.0), 1.0, param2=0.5),))
    with pytest.raises(MissionError) as exc:
        validate(turns, (0.0, 0.0, 0.0))  # the planner reads the same range
    assert exc.value.result == Result.INVALID and "|radius| >= 1" in exc.value.text
