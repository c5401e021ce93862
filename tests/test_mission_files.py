"""link.mission.files: QGC WPL 110 and .plan (with fence, rally points, complex items), written and read back; errors;
what the vehicle flies; MAVLink items."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
from pymavlink import mavutil, mavwp

from link.mission.item import Item
from link.mission.files import (
    DEFAULT_HOME,
    Home,
    Mission,
    MissionFileError,
    check_flyable,
    parse_plan,
    parse_waypoints,
    plan_dict,
    plan_text,
    read_mission,
    waypoints_text,
    write_mission,
)

M = mavutil.mavlink
HOME = Home(-35.3632621, 149.1652374, 584.19)


def mixed_mission() -> Mission:
    return Mission(
        HOME,
        (
            Item(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, 0), HOME.lat, HOME.lon, 10.0),
            Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (1, 2.5, -1, 0)),
            Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, (0, 0, 0, 0), -35.3631, 149.1653, 600.5),
            Item(M.MAV_CMD_NAV_LOITER_TIME, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (4.5, 0, 0, 0), -35.3630,
                 149.1654, 12.25),
            Item(M.MAV_CMD_NAV_SPLINE_WAYPOINT, M.MAV_FRAME_LOCAL_NED, (0, 0, 0, 0), 3.5, -2.25, -8.0),
            Item(M.MAV_CMD_NAV_LAND, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, 0.5), -35.3630123, 149.1654321,
                 0.0, autocontinue=False),
        ),
        cruise_speed=3.0,
        hover_speed=2.5,
    )


def test_waypoints_round_trip(tmp_path):
    m = mixed_mission()
    path = write_mission(m, tmp_path / "m.waypoints")
    back = read_mission(path)
    assert back.home == m.home and back.items == m.items
    assert back.hover_speed is None  # WPL has no speeds


def test_plan_round_trip(tmp_path):
    m = mixed_mission()
    path = write_mission(m, tmp_path / "m.plan")
    assert read_mission(path) == m


def test_waypoints_layout_is_qgc_wpl_110():
    lines = waypoints_text(mixed_mission()).splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [ln.split("\t") for ln in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    assert [int(r[0]) for r in rows] == list(range(len(rows)))
    assert rows[0][1:4] == ["1", "0", "16"]  # home: current, MAV_FRAME_GLOBAL, NAV_WAYPOINT
    assert [float(v) for v in rows[0][8:11]] == [HOME.lat, HOME.lon, HOME.alt]
    assert all(r[1] == "0" for r in rows[1:])
    assert rows[-1][11] == "0" and rows[1][11] == "1"  # autocontinue


def test_mavwp_reads_what_we_write_and_we_read_what_mavwp_writes(tmp_path):
    m = mixed_mission()
    ours = write_mission(m, tmp_path / "ours.waypoints")
    wp = mavwp.MAVWPLoader()
    assert wp.load(str(ours)) == len(m.items) + 1
    for i, item in enumerate(m.items, start=1):
        w = wp.wp(i)
        assert (w.command, w.frame, w.x, w.y, w.z) == (item.command, item.frame, item.lat, item.lon, item.alt)
        assert (w.param1, w.param2, w.param3, w.param4) == item.params
    theirs = tmp_path / "theirs.waypoints"
    wp.save(str(theirs))  # pymavlink's writer: %f, six decimals
    back = read_mission(theirs)
    assert len(back.items) == len(m.items)
    for a, b in zip(back.items, m.items):
        assert (a.command, a.frame, a.autocontinue) == (b.command, b.frame, b.autocontinue)
        assert a.lat == pytest.approx(b.lat, abs=1e-6) and a.alt == pytest.approx(b.alt, abs=1e-6)


def test_mission_planner_home_with_command_0_is_accepted():
    text = "QGC WPL 110\n0\t1\t0\t0\t0\t0\t0\t0\t1.5\t2.5\t10\t1\n1\t0\t3\t22\t0\t0\t0\t0\t1.5\t2.5\t5\t1\n"
    m = parse_waypoints(text)
    assert m.home == Home(1.5, 2.5, 10.0) and len(m.items) == 1


def test_plan_writes_nan_as_null_and_reads_it_back():
    m = Mission(HOME, (Item(M.MAV_CMD_NAV_TAKEOFF, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                            (0, 0, 0, math.nan), HOME.lat, HOME.lon, 5.0),))
    d = plan_dict(m)
    assert d["mission"]["items"][0]["params"][3] is None
    json.loads(plan_text(m))  # strict JSON (no NaN token)
    back = parse_plan(json.loads(plan_text(m)))
    assert math.isnan(back.items[0].params[3])


def test_plan_lists_altitude_fields_only_for_positional_items():
    items = plan_dict(mixed_mission())["mission"]["items"]
    assert "Altitude" not in items[1]  # DO_CHANGE_SPEED
    assert items[0]["AltitudeMode"] == 1 and items[0]["Altitude"] == 10
    assert items[2]["AltitudeMode"] == 2  # MAV_FRAME_GLOBAL: AMSL
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))


@pytest.mark.parametrize(
    "text, match",
    [
        ("QGC WPL 100\n", "not a QGC WPL 110"),
        ("", "not a QGC WPL 110"),
        ("QGC WPL 110\n", "no home"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\n", "11 columns"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\tx\t1\n", r":2: could not convert"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n2\t0\t3\t16\t0\t0\t0\t0\t1\t2\t3\t1\n",
         "index 2, expected 1"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n1\t0\t3\t9999\t0\t0\t0\t0\t1\t2\t3\t1\n",
         "unknown command 9999"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n1\t0\t77\t16\t0\t0\t0\t0\t1\t2\t3\t1\n",
         "unknown frame 77"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n1\t0\t3\t16\t0\t0\t0\t0\t95\t2\t3\t1\n",
         "out of range"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\tnan\t1\n", "not finite"),
        ("QGC WPL 110\n0\t1\t3\t16\t0\t0\t0\t0\t1\t2\t3\t1\n1\t0\t3\t16\t0\t0\t0\t0\t1\t2\tinf\t1\n",
         "not finite"),
    ],
)
def test_bad_waypoints_are_refused_with_the_reason(text, match):
    with pytest.raises(MissionFileError, match=match):
        parse_waypoints(text)


def _plan(**mission):
    base = plan_dict(mixed_mission())
    base["mission"].update(mission)
    return base


@pytest.mark.parametrize(
    "obj, match",
    [
        ([], "not a QGroundControl plan"),
        ({"fileType": "Fence"}, "not a QGroundControl plan"),
        ({"fileType": "Plan"}, "no \"mission\""),
        (_plan(version=1), "mission version 1"),
        (_plan(plannedHomePosition=[1, 2]), "plannedHomePosition"),
        (_plan(plannedHomePosition=[1, 2, "x"]), "not a number"),
        (_plan(items={}), "items must be a list"),
        (_plan(items=[{"type": "ComplexItem", "complexItemType": "survey"}]), "without its generated items"),
        (_plan(items=[{"type": "ComplexItem", "complexItemType": "StructureScan"}]), "only survey and CorridorScan"),
        (_plan(items=[{"type": "Waypoint"}]), "only SimpleItem and the survey and CorridorScan"),
        (_plan(items=[{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0] * 6}]), "list of 7"),
        (_plan(items=[{"type": "SimpleItem", "command": "16", "frame": 3, "params": [0] * 7}]),
         "command must be an integer"),
        (_plan(items=[{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0] * 7,
                       "autoContinue": 1}]), "autoContinue"),
    ],
)
def test_bad_plans_are_refused_with_the_reason(obj, match):
    with pytest.raises(MissionFileError, match=match):
        parse_plan(obj)


def test_read_mission_file_errors(tmp_path):
    with pytest.raises(MissionFileError, match="no such mission file"):
        read_mission(tmp_path / "missing.plan")
    with pytest.raises(MissionFileError, match="is a directory"):
        read_mission(tmp_path)
    bad = tmp_path / "bad.plan"
    bad.write_text("{ not json")
    with pytest.raises(MissionFileError, match="invalid JSON"):
        read_mission(bad)
    binary = tmp_path / "bin.waypoints"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(MissionFileError, match="not a text file"):
        read_mission(binary)
    with pytest.raises(MissionFileError, match="cannot tell the format"):
        write_mission(mixed_mission(), tmp_path / "m.txt")


def test_home_parse():
    assert Home.parse("47.1, 8.2, 400") == Home(47.1, 8.2, 400.0)
    for bad in ("47.1,8.2", "a,b,c", "91,0,0", "0,181,0", "0,0,nan"):
        with pytest.raises(MissionFileError):
            Home.parse(bad)
    assert DEFAULT_HOME.alt > 0


def test_check_flyable():
    check_flyable(mixed_mission())
    servo = Mission(HOME, (Item(M.MAV_CMD_DO_SET_SERVO, M.MAV_FRAME_MISSION, (1, 1500, 0, 0)),))
    with pytest.raises(MissionFileError, match="item 0: MAV_CMD_DO_SET_SERVO is not a command"):
        check_flyable(servo)
    terrain = Mission(HOME, (Item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, (0, 0, 0, 0),
                                  HOME.lat, HOME.lon, 5),))
    with pytest.raises(MissionFileError, match="MAV_FRAME_GLOBAL_TERRAIN_ALT is not supported"):
        check_flyable(terrain)
    # The capability table's ranges: 15 m/s at most, hold times up to an hour.
    fast = Mission(HOME, (Item(M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (1, 20.0, -1, 0)),))
    with pytest.raises(MissionFileError, match=r"item 0: MAV_CMD_DO_CHANGE_SPEED param2 20: not a speed in \(0, 15\]"):
        check_flyable(fast)
    long_hold = Mission(HOME, (Item(M.MAV_CMD_NAV_LOITER_TIME, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (4000, 0, 0, 0),
                                    HOME.lat, HOME.lon, 5),))
    with pytest.raises(MissionFileError, match=r"param1 4000: not a loiter time in \[0, 3600\] s"):
        check_flyable(long_hold)
    with pytest.raises(MissionFileError, match="no items"):
        check_flyable(Mission(HOME, ()))


def test_mission_item_int_survives_the_wire():
    """Encoded by pymavlink as MISSION_ITEM_INT and decoded again, every item comes back."""
    sender = M.MAVLink(None, srcSystem=255, srcComponent=190)
    receiver = M.MAVLink(None)
    for seq, item in enumerate(mixed_mission().items):
        msg = item.to_int(seq, 1, 1)
        buf = msg.pack(sender)
        got = receiver.parse_char(bytearray(buf))
        assert got.get_type() == "MISSION_ITEM_INT" and got.seq == seq
        assert (got.target_system, got.target_component) == (1, 1)
        back = Item.from_message(got)
        assert (back.command, back.frame, back.autocontinue) == (item.command, item.frame, item.autocontinue)
        assert back.params == pytest.approx(item.params, abs=1e-6)
        tol = 1e-7 if item.frame != M.MAV_FRAME_LOCAL_NED else 1e-4
        assert back.lat == pytest.approx(item.lat, abs=tol) and back.lon == pytest.approx(item.lon, abs=tol)
        assert back.alt == pytest.approx(item.alt, abs=1e-5)
    spline = mixed_mission().items[4]
    assert spline.to_int(0).x == 35000  # local frames: metres x 1e4
    assert mixed_mission().items[2].to_int(0).x == -353631000  # global: deg x 1e7


def test_numbers_are_mavutils():
    from link.mission import item

    for name in ("MAV_CMD_NAV_TAKEOFF", "MAV_CMD_NAV_SPLINE_WAYPOINT", "MAV_CMD_NAV_LAND", "MAV_CMD_DO_CHANGE_SPEED",
                 "MAV_FRAME_GLOBAL_RELATIVE_ALT", "MAV_FRAME_MISSION", "MAV_TYPE_QUADROTOR", "MAV_AUTOPILOT_PX4"):
        assert getattr(item.mavlink, name) == getattr(mavutil.mavlink, name)


# --------------------------------------------------------------------------- fence, rally points, complex items
def _at(north, east):
    return HOME.to_geodetic(north, east, 0.0)[:2]


def fenced_mission() -> Mission:
    g, rel = M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT
    inc, exc = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    square = [Item(inc, g, (4.0, 0, 0, 0), *_at(n, e), 0.0, False) for n, e in ((-50, -50), (-50, 50), (50, 50),
                                                                                 (50, -50))]
    triangle = [Item(exc, g, (3.0, 0, 0, 0), *_at(n, e), 0.0, False) for n, e in ((10, 10), (20, 10), (15, 20))]
    circle = Item(M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, g, (7.5, 0, 0, 0), *_at(-20, -20), 0.0, False)
    ret = Item(M.MAV_CMD_NAV_FENCE_RETURN_POINT, rel, (0, 0, 0, 0), *_at(-5, 0), 12.0, False)
    rally = tuple(Item(M.MAV_CMD_NAV_RALLY_POINT, rel, (0, 0, 0, 0), *_at(n, e), alt, False)
                  for n, e, alt in ((30, -30, 20.0), (-30, 30, 25.5)))
    return Mission(HOME, mixed_mission().items, 3.0, 2.5, fence=tuple(square + triangle + [circle, ret]), rally=rally)


def test_plan_round_trip_with_fence_and_rally_points(tmp_path):
    m = fenced_mission()
    path = write_mission(m, tmp_path / "f.plan")
    assert read_mission(path) == m
    plan = json.loads(path.read_text())
    fence = plan["geoFence"]
    assert fence["version"] == 2 and len(fence["polygons"]) == 2 and len(fence["circles"]) == 1
    assert fence["polygons"][0]["inclusion"] is True and fence["polygons"][1]["inclusion"] is False
    assert len(fence["polygons"][0]["polygon"]) == 4 and fence["polygons"][0]["version"] == 1
    assert fence["circles"][0] == {"circle": {"center": list(_at(-20, -20)), "radius": 7.5}, "inclusion": False,
                                   "version": 1}
    assert fence["breachReturn"] == [*_at(-5, 0), 12]
    assert plan["rallyPoints"] == {"points": [[*_at(30, -30), 20], [*_at(-30, 30), 25.5]], "version": 2}
    check_flyable(m)


def test_what_qgroundcontrol_writes_is_read_to_what_it_uploads():
    plan = _plan()
    plan["geoFence"] = {"circles": [{"circle": {"center": [47.1, 8.1], "radius": 30}, "inclusion": True,
                                     "version": 1}],
                        "polygons": [{"inclusion": False, "polygon": [[47.0, 8.0], [47.0, 8.001], [47.001, 8.0]],
                                      "version": 1}],
                        "version": 2}
    plan["rallyPoints"] = {"points": [[47.2, 8.2, 40]], "version": 2}
    m = parse_plan(plan)
    assert [(i.command, i.frame, i.params[0], i.autocontinue) for i in m.fence] == \
        [(M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, M.MAV_FRAME_GLOBAL, 3.0, False)] * 3 + \
        [(M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_FRAME_GLOBAL, 30.0, False)]
    assert (m.fence[1].lat, m.fence[1].lon) == (47.0, 8.001)
    assert m.rally == (Item(M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0, 0, 0, 0), 47.2, 8.2, 40.0,
                            False),)
    plan["geoFence"] = {"polygon": [[1, 2]], "version": 1}  # QGroundControl ignores a version 1 fence
    assert parse_plan(plan).fence == ()


def test_survey_and_corridor_scan_complex_items_are_their_generated_items_in_place():
    wp = {"autoContinue": True, "command": 16, "doJumpId": 3, "frame": 3, "params": [0, 0, 0, None, 47.1, 8.1, 15],
          "type": "SimpleItem"}
    trig = {"autoContinue": True, "command": 206, "doJumpId": 4, "frame": 2, "params": [25, 0, 1, 0, 0, 0, 0],
            "type": "SimpleItem"}
    items = plan_dict(mixed_mission())["mission"]["items"]
    for kind, extra in (("survey", {"angle": 0, "polygon": [[47.1, 8.1]]}), ("CorridorScan", {"CorridorWidth": 50})):
        complex_item = {"TransectStyleComplexItem": {"Items": [wp, trig, wp], "version": 2},
                        "complexItemType": kind, "type": "ComplexItem", "version": 5, **extra}
        m = parse_plan(_plan(items=items[:2] + [complex_item] + items[2:]))
        assert len(m.items) == len(items) + 3
        assert [i.command for i in m.items[2:5]] == [16, 206, 16] and m.items[2].lat == 47.1
        assert math.isnan(m.items[2].params[3]) and m.items[5] == mixed_mission().items[2]


@pytest.mark.parametrize("fence, match", [
    ({"version": 3, "polygons": [], "circles": []}, "geoFence version 3"),
    ({"version": 2, "polygons": {}, "circles": []}, "geoFence.polygons must be a list"),
    ({"version": 2, "polygons": [{"inclusion": True}], "circles": []}, "polygon 0: expected"),
    ({"version": 2, "polygons": [{"inclusion": 1, "polygon": []}], "circles": []}, "inclusion must be"),
    ({"version": 2, "polygons": [{"polygon": [[91, 0], [0, 0], [0, 1]]}], "circles": []}, "out of range"),
    ({"version": 2, "polygons": [], "circles": [{"circle": {"center": [1, 2]}}]}, "circle 0: None is not a number"),
    ({"version": 2, "polygons": [], "circles": [], "breachReturn": [1, 2]}, r"breachReturn: expected \[lat, lon, alt\]"),
    ([], "geoFence must be an object"),
])
def test_bad_fences_in_a_plan_are_refused_with_the_reason(fence, match):
    plan = _plan()
    plan["geoFence"] = fence
    with pytest.raises(MissionFileError, match=match):
        parse_plan(plan)


def test_bad_rally_points_in_a_plan_are_refused_with_the_reason():
    for rally, match in (({"points": [[1, 2]], "version": 2}, "rally point 0: expected"),
                         ({"points": [[1, 2, 3]], "version": 1}, "rallyPoints version 1"),
                         ({"points": {}}, "rallyPoints must be")):
        plan = _plan()
        plan["rallyPoints"] = rally
        with pytest.raises(MissionFileError, match=match):
            parse_plan(plan)


def test_check_flyable_judges_the_fence_and_the_rally_points_as_an_upload_does():
    m = fenced_mission()
    two = dataclasses.replace(m, fence=tuple(dataclasses.replace(i, params=(2.0, 0, 0, 0)) for i in m.fence[:2]))
    with pytest.raises(MissionFileError, match="fence item 0: .* 3 or more vertices, not 2"):
        check_flyable(two)
    open_polygon = dataclasses.replace(m, fence=m.fence[:3])
    with pytest.raises(MissionFileError, match="the fence ends after 3 of the 4 vertices"):
        check_flyable(open_polygon)
    bad_rally = dataclasses.replace(m, rally=(dataclasses.replace(m.rally[0], frame=M.MAV_FRAME_LOCAL_NED),))
    with pytest.raises(MissionFileError, match="rally point 0: .* rally points are global"):
        check_flyable(bad_rally)
    with pytest.raises(MissionFileError, match="last polygon has 3 of its 4 vertices"):
        plan_dict(open_polygon)
