"""controller/autopilot/fence.py: PX4's inclusion / exclusion rule, distance limits, and the checks of a new fence."""

from __future__ import annotations

import math

import pytest

from controller.autopilot.fence import Fence, FenceError

SQUARE = ((0.0, 0.0), (20.0, 0.0), (20.0, 20.0), (0.0, 20.0))


def test_inside_an_inclusion_and_outside_every_exclusion():
    f = Fence.build([(True, SQUARE, 0.0), (False, ((10.0, 10.0),), 3.0)])
    assert f.breach((5.0, 5.0, -5.0)) is None
    assert f.breach((10.0, 11.0, -5.0)) == "inside exclusion zone 2"
    assert f.breach((25.0, 5.0, -5.0)) == "outside the inclusion zones"
    two = Fence.build([(True, SQUARE, 0.0), (True, ((50.0, 0.0),), 5.0)])
    assert two.breach((52.0, 1.0, -1.0)) is None  # inside one of two inclusions is enough (PX4)


def test_distance_limits_and_an_empty_fence():
    f = Fence.build([])
    assert f.empty and f.breach((500.0, 0.0, -100.0)) is None
    assert f.breach((30.0, 40.0, -5.0), max_hor=49.0).startswith("50 m from home")
    assert f.breach((0.0, 0.0, -61.0), max_ver=60.0).startswith("61 m above home")


def test_first_breach_along_a_path():
    f = Fence.build([(True, SQUARE, 0.0)])
    path = [(1.0, 1.0, -2.0), (10.0, 10.0, -2.0), (30.0, 10.0, -2.0), (5.0, 5.0, -2.0)]
    assert f.first_breach(path) == (2, "outside the inclusion zones")
    assert f.first_breach(path[:2]) is None


@pytest.mark.parametrize("zones, fault", [
    ([(True, ((0.0, 0.0), (1.0, 1.0)), 0.0)], "3 or more vertices"),
    ([(True, ((0.0, 0.0), (math.nan, 1.0), (1.0, 0.0)), 0.0)], "not finite"),
    ([(False, ((0.0, 0.0), (1.0, 1.0)), 5.0)], "one centre"),
    ([(False, ((0.0, 0.0), (1.0, 1.0), (2.0, 3.0)), 5.0)], "no radius"),
    ([(True, ((5000.0, 0.0),), 5.0)], "from home"),
])
def test_bad_fences_name_the_zone(zones, fault):
    with pytest.raises(FenceError) as exc:
        Fence.build([(True, SQUARE, 0.0)] + zones)
    assert fault in exc.value.text and exc.value.index == 1


@pytest.mark.parametrize("degenerate", [
    (True, ((0.0, 0.0),), 0.0),  # MAVSDK's geofence.py: a zero-radius inclusion circle at home
    (True, ((3.0, 3.0),), -4.0),
    (True, ((0.0, 0.0), (1.0, 1.0), (2.0, 2.0)), 0.0),  # a polygon without area
])
def test_degenerate_zones_are_stored_as_sent_and_hold_no_point(degenerate):
    """PX4 stores fence items as sent (a circle's radius taken from param1 unchecked) and its geofence finds no
    point inside such a zone: beside a real inclusion polygon the fence is the polygon."""
    f = Fence.build([(True, SQUARE, 0.0), degenerate])
    assert f.zones[1].vertices == degenerate[1] and f.zones[1].radius == degenerate[2]
    assert not f.zones[1].contains(0.0, 0.0) and not f.zones[1].contains(3.0, 3.0)
    assert f.breach((1.0, 1.0, -2.0)) is None and f.breach((30.0, 1.0, -2.0)) == "outside the inclusion zones"
    alone = Fence.build([degenerate])
    assert alone.breach((0.0, 0.0, -2.0)) == "outside the inclusion zones"  # an inclusion zone nobody is in
